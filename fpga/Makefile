# CCPU RTL: lint, synthesis reports, the iCEBreaker bitstream and the physics bench.
# `make -C fpga help`. Vivado (Basys 3) is not used here: see boards/basys3/build.tcl.

RTL := $(wildcard rtl/*.v)
BUILD := build
PYTHON ?= ../.venv/bin/python
NEXTPNR_SEED ?= 1
# iCEBreaker clock in MHz: 48, or 24 (a build that meets timing, see docs/ccpu.md)
PLL_MHZ ?= 48
ICE_DEFS := $(if $(filter 24,$(PLL_MHZ)),-DPLL_24MHZ,)
ICE := $(BUILD)/icebreaker$(PLL_MHZ)

.PHONY: help lint synth bitstream timing timing-sweep gatesim bench clean

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 14

lint: ## verilator --lint-only -Wall on every module, zero warnings allowed
	@for f in $(RTL); do verilator --lint-only -Wall -Irtl $$f || exit 1; done
	@echo "lint: $(words $(RTL)) modules clean"

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/ice40_synth.log: $(RTL) | $(BUILD)
	yosys -q -l $@ -p "read_verilog -Irtl $(RTL); synth_ice40 -top ccpu_top; tee -o $(BUILD)/ice40_stat.txt stat"

$(BUILD)/xc7_synth.log: $(RTL) | $(BUILD)
	yosys -q -l $@ -p "read_verilog -Irtl $(RTL); synth_xilinx -family xc7 -top ccpu_top; tee -o $(BUILD)/xc7_stat.txt stat"

synth: $(BUILD)/ice40_synth.log $(BUILD)/xc7_synth.log ## yosys resource reports: iCE40 and Xilinx 7-series
	@$(PYTHON) scripts/resources.py synth $(BUILD)

$(ICE).json: $(RTL) boards/icebreaker/icebreaker_top.v | $(BUILD)
	yosys -q -l $(ICE)_synth.log -p "read_verilog $(ICE_DEFS) -Irtl $(RTL) boards/icebreaker/icebreaker_top.v; synth_ice40 -top icebreaker_top -json $@"

# the seed of the last place and route, rewritten only when it changes, so a new
# NEXTPNR_SEED places and routes again
$(BUILD)/nextpnr_seed: FORCE | $(BUILD)
	@echo $(NEXTPNR_SEED) | cmp -s - $@ || echo $(NEXTPNR_SEED) > $@

.PHONY: FORCE
FORCE:

# --timing-allow-fail: the report states the Fmax; resources.py says whether it meets PLL_MHZ
$(ICE).asc $(ICE).sdf &: $(ICE).json boards/icebreaker/icebreaker.pcf $(BUILD)/nextpnr_seed
	nextpnr-ice40 -q --up5k --package sg48 --freq $(PLL_MHZ) --seed $(NEXTPNR_SEED) --timing-allow-fail \
	  --pcf boards/icebreaker/icebreaker.pcf --json $< --asc $@ \
	  --report $(ICE)_report.json --sdf $(ICE).sdf -l $(ICE)_pnr.log

$(ICE).bin: $(ICE).asc
	icepack $< $@

bitstream: $(ICE).bin ## iCEBreaker (UP5K) bitstream (PLL_MHZ=48 or 24): yosys, nextpnr-ice40, icepack; Fmax
	@$(PYTHON) scripts/resources.py pnr $(ICE)_report.json $(PLL_MHZ)

# the Fmax every seed must reach (10% over the 48 MHz clock); the SDF is the bitstream's own
# placement and routing
TIMING_MHZ ?= 53
timing: $(ICE).sdf ## every register input's slack at TIMING_MHZ (default 53) from nextpnr's SDF, by block
	@$(PYTHON) scripts/sdf_slack.py $(ICE).sdf $(TIMING_MHZ)

# the seeds of the sweep, and how many place and route at once (one per core)
SWEEP_SEEDS ?= 1-7
SWEEP_JOBS ?= 2
timing-sweep: $(ICE).json ## place and route seeds 1-7 (2 at a time): Fmax and logic cells per seed, the worst
	@$(PYTHON) scripts/timing_sweep.py $(ICE).json boards/icebreaker/icebreaker.pcf $(BUILD)/sweep$(PLL_MHZ) \
	  --seeds $(SWEEP_SEEDS) --jobs $(SWEEP_JOBS) --freq $(PLL_MHZ)

# the long scene: encoder lines (4x counts per revolution) and fixes
GATESIM_LINES ?= 128
GATESIM_FIXES ?= 1
gatesim: ## synthesised netlist (synth_ice40) vs RTL through the end-to-end bench: UART bytes and times
	$(PYTHON) -m theodolite_hdl.gatesim --lines $(GATESIM_LINES) --fixes $(GATESIM_FIXES)

# the proofs (fpga/formal/*.sby; all by default), e.g. FORMAL=uart_tx or FORMAL=slip_tx:bmc
FORMAL ?=
.PHONY: formal
formal: ## SymbiYosys proofs (yowasp), 2 at a time: PASS/FAIL, mode and depth, time per proof
	@$(PYTHON) formal/run.py $(FORMAL)

bench: ## the CCPU benchmark (theodolite bench ccpu): revolutions per fix, accuracy, speed
	$(PYTHON) -m theodolite.cli bench ccpu

clean: ## remove build outputs
	rm -rf $(BUILD)
