"""Memory estimates of the simulation front doors, checked before they allocate.

Each estimate counts the float64 arrays that grow with the size arguments, at their
peak (a copy made while the other is alive counts twice); what stays fixed (the
model, the path, SciPy's step history of one piece) is left out. The front doors
pass them to :func:`repik.limits.require_memory`, which refuses a job beyond the free
memory unless ``force_large``.

- :func:`batch_bytes`: :func:`~repik.simulation.batch.integrate_batch` of ``B`` starts,
  ``S = cycles · steps_per_cycle`` steps: the task velocity at every stage of every step
  (``S · s · m``, built once per cycle and then tiled, so twice), and the saved states
  ``B · S_saved · n`` (``S_saved = S + 1`` with ``record_steps``, else ``cycles``), held
  twice (the kernel's and the copy the result keeps), with their mask of stopped
  entries, and with ``record_steps`` the first stage of every step ``B · S · n`` (the
  compiled backend's ``qdot_steps``); and one step's workspace per start (``G``,
  ``J`` and their products, ``12 n m``, and the ``s`` stages).
- :func:`sample_bytes`: one sample of a :class:`~repik.simulation.result.SimulationResult`,
  its arrays and the temporaries that build them (``q`` twice, ``q̇``, ``f(q)``, the
  desired task value and velocity, ``h``, four scalars, and ``G(q)`` with ``J(q)`` while
  ``q̇ = G ẋ`` is evaluated, ``5 n m`` in all).
- :func:`adaptive_bytes`: :func:`~repik.simulation.simulate.simulate`,
  ``cycles · pieces · samples_per_segment`` samples.
- :func:`fixed_bytes`: :func:`~repik.simulation.fixed.simulate_fixed`, one recorded
  batch start and a sample per step and piece end.
"""

from __future__ import annotations

FLOAT = 8  # bytes of a float64


def batch_bytes(
    starts: int, cycles: int, steps_per_cycle: int, n: int, m: int, stages: int, record: bool
) -> int:
    """Peak bytes of ``integrate_batch`` (module docstring); ``stages``: the tableau's."""
    steps = cycles * steps_per_cycle
    saved = steps + 1 if record else cycles
    task = FLOAT * steps * (2 * stages * m + 4)  # ẋ tiled, h, s and the saved indices
    work = FLOAT * starts * (12 * n * m + 2 * stages * n)  # one step's G, J and stages
    rates = FLOAT * starts * steps * n if record else 0  # qdot_steps
    return task + work + rates + starts * saved * (2 * FLOAT * n + 3)  # two copies, a mask


def sample_bytes(n: int, m: int, r: int) -> int:
    """Bytes per sample of a single-start result (module docstring)."""
    return FLOAT * (8 + 4 * n + 4 * m + r + 5 * n * m)


def adaptive_bytes(
    cycles: int, pieces: int, samples_per_segment: int, n: int, m: int, r: int
) -> int:
    """Peak bytes of the samples of ``simulate`` (module docstring)."""
    return cycles * pieces * samples_per_segment * sample_bytes(n, m, r)


def fixed_bytes(
    cycles: int, steps_per_cycle: int, pieces: int, n: int, m: int, r: int, stages: int
) -> int:
    """Peak bytes of ``simulate_fixed`` (module docstring)."""
    samples = cycles * (steps_per_cycle + pieces)
    recorded = batch_bytes(1, cycles, steps_per_cycle, n, m, stages, True)
    return recorded + samples * sample_bytes(n, m, r)
