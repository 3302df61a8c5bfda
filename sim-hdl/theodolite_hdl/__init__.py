"""The CCPU's cocotb benches as a package: the runner, the bus models and the physics bench.

Installed in editable mode from the checkout by `make deps` (`pip install -e sim-hdl`), so the
host's dev layer (theodolite.dev.ccpu_sim) and the module tests import it by name. It drives
the Verilog in ../fpga/rtl and uses the host core (theodolite.laser, theodolite.protocol) as the
real host would; the host core never imports it.
"""
