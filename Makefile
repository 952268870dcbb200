# The two commands of the README. Each does all set-up by itself (scripts/setup.sh).
.PHONY: demo test setup bench

OUT ?= out/demo

setup:
	@bash scripts/setup.sh

demo: setup
	.venv/bin/millipcd demo -o $(OUT)

test: setup
	.venv/bin/ruff check .
	.venv/bin/python -m pytest -n 2 tests   # pytest-xdist: one worker per core

bench: setup
	.venv/bin/python benchmarks/bench_imaging.py
