# CCPU RTL: lint now; synth and bitstream arrive with the CCPU issue. `make -C fpga help`.

RTL := $(wildcard rtl/*.v)

.PHONY: help lint clean

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 10

lint: ## verilator --lint-only -Wall on every module, zero warnings allowed
	@for f in $(RTL); do verilator --lint-only -Wall -Irtl $$f || exit 1; done
	@echo "lint: $(words $(RTL)) modules clean"

clean: ## remove build outputs
	rm -rf build
