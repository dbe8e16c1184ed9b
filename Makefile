# HRP-2 whole-body tasks on ROS 2 Jazzy (PyPI wheels). Every target bootstraps what it needs.
.PHONY: build demo test bench clean

build:
	scripts/bootstrap.sh

demo: build
	.venv/bin/python3 scripts/demo.py

test: build
	scripts/run_tests.sh

bench: build
	.venv/bin/python3 scripts/bench.py --out bench.json

clean:
	rm -rf build install log .venv .pytest_cache
