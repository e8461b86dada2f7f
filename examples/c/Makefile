# The C example: the Panda circle of ../panda_circle.toml driven by two exported
# controls, its pseudoinverse and the design of ../panda_design.toml.
#
#   make run        export (repik), build (cc) and run ./cycle
#   make clean      remove what make wrote
#
# make runs repik three times, into build/ and design/:
#   repik design ../panda_design.toml --out design --no-figures --quiet   (about 1 min)
#   repik export ../panda_circle.toml --control pinv --task --prefix pinv --out build
#   repik export design/design.json --prefix designed --out build
# --task writes build/pinv_task.h: the experiment's start, circle, speed and cycles, so
# the C drives the very task of the experiment file. Variables: REPIK (how to call
# repik, e.g. REPIK="python -m repik"), CC, EXAMPLES (the folder of the two .toml
# files), DESIGN (a design.json to export instead of designing one).

REPIK ?= repik
CC ?= cc
CFLAGS = -std=c99 -O2 -Wall -Wextra -Werror -pedantic
EXAMPLES ?= ..
DESIGN ?= design/design.json

cycle: cycle.c build/pinv.c build/designed.c
	$(CC) $(CFLAGS) -Ibuild cycle.c build/pinv.c build/designed.c -o $@ -lm

run: cycle
	./cycle

build/pinv.c: $(EXAMPLES)/panda_circle.toml
	$(REPIK) export $(EXAMPLES)/panda_circle.toml --control pinv --task --prefix pinv --out build --quiet

build/designed.c: $(DESIGN) build/pinv.c
	$(REPIK) export $(DESIGN) --prefix designed --out build --quiet

design/design.json: $(EXAMPLES)/panda_design.toml
	$(REPIK) design $(EXAMPLES)/panda_design.toml --out design --no-figures --quiet

clean:
	rm -rf build design cycle

.PHONY: run clean
