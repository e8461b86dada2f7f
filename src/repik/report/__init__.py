"""Reporting: results files and their schema, terminal tables, figures, output folders."""
