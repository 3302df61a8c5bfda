# theodolite: one Makefile for firmware, FPGA, host tools and tests. `make help` lists targets.

VENV := .venv
PY := $(VENV)/bin/python
PYTEST_MARKERS ?= not slow

.PHONY: help deps test test-all protocol firmware sim board-bootloader fpga-lint lint format wheel demo bench reliability clean

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 12

deps: ## install Debian packages and .venv (idempotent)
	@scripts/deps.sh

test: deps ## run every test layer except slow campaigns (one pytest run)
	@$(PY) -m pytest -m "$(PYTEST_MARKERS)" --durations=25; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "error: pytest collected no tests" >&2; exit 1; fi; exit $$rc

test-all: ## run every test, slow campaigns included
	@$(MAKE) --no-print-directory test PYTEST_MARKERS=

protocol: deps ## regenerate headers and spec modules from protocol/*.toml and VERSION
	@$(PY) -m theodolite.dev.codegen

firmware: deps ## build the AVR firmware (firmware-avr/build/mona.elf, .hex, .eep)
	@$(MAKE) --no-print-directory -C firmware-avr all

sim: deps ## build the virtual Mona board (simavr harness)
	@$(MAKE) --no-print-directory -C firmware-avr sim

FLASH ?= mona-flash.bin
board-bootloader: sim ## the virtual board as a new Arduino Mega (flash in FLASH); make flash targets it
	@$(VENV)/bin/theodolite sim board --bootloader --flash $(FLASH)

fpga-lint: deps ## verilator --lint-only -Wall over fpga/rtl
	@$(MAKE) --no-print-directory -C fpga lint

lint: deps fpga-lint ## ruff, mypy over the core library, generated-file freshness, Verilog lint
	@$(VENV)/bin/ruff check .
	@$(VENV)/bin/ruff format --check .
	@cd host && ../$(VENV)/bin/mypy
	@$(PY) -m theodolite.dev.codegen --check

format: deps ## apply ruff format
	@$(VENV)/bin/ruff format .

wheel: deps ## the host package as a wheel in dist/, for a lab machine without the checkout
	@rm -rf dist && $(PY) -m pip wheel -q --no-deps --no-build-isolation -w dist ./host
	@ls dist/*.whl

demo: deps ## the main job on the simulators, step by step; outputs in demo-out/ (<= 5 min)
	@$(PY) -m theodolite.dev.demo --out demo-out

bench: deps ## every subsystem's benchmark; bench-out/REPORT.md and report.json
	@$(PY) -m theodolite.dev.benchreport --out bench-out

SEED ?= 1
SCALE ?= full
CAMPAIGN ?=
reliability: deps firmware sim ## fuzzing, power cuts, faults, bad input; replay: SEED=n CAMPAIGN=name SCALE=one
	@$(PY) -m theodolite.dev.reliability $(foreach c,$(CAMPAIGN),--campaign $(c)) --seed $(SEED) --scale $(SCALE)

clean: ## remove build outputs (keeps .venv)
	@$(MAKE) --no-print-directory -C firmware-avr clean
	@$(MAKE) --no-print-directory -C fpga clean
	@rm -rf sim-hdl/sim_build .pytest_cache dist
