"""The dev layer: what runs from the source checkout (theodolite.dev.checkout finds it).

The virtual Mona board (board), the CCPU simulator driver (ccpu_sim, over the checkout's
theodolite_hdl package), the protocol code generator (codegen), the C kernel reference
(ckernel), the benchmarks (bench), `make demo` (demo) and `make bench` (benchreport). It
depends on the core; the core never imports it.
"""
