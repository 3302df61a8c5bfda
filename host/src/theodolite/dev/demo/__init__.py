"""`make demo`: the whole mission on the simulators, step by step, outputs under demo-out/.

Bearing half: firmware build, virtual Mona board, the paper's plan collected over the serial
protocol, GA and lsq calibration, upload and persistence check, on-board bearings on a
held-out plan (Tables 4, 6, 9, 10). Laser half: the CCPU Verilog in Icarus along an arm path
like the thesis's Section 6.4. Every figure printed comes from a run in this process.
"""
