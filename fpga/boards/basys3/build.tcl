# Vivado non-project build for the Basys 3: vivado -mode batch -source boards/basys3/build.tcl
# (run from fpga/; writes build/basys3/ccpu_basys3.bit and utilisation/timing reports).
# Vivado is not installed on the development machine; this script is untested there.
set here [file dirname [info script]]
set root [file normalize $here/../..]
set out  $root/build/basys3
file mkdir $out

read_verilog [glob $root/rtl/*.v] $here/basys3_top.v
read_xdc $here/basys3.xdc
set_property include_dirs [list $root/rtl] [current_fileset]

synth_design -top basys3_top -part xc7a35tcpg236-1 -include_dirs $root/rtl
opt_design
place_design
route_design
report_utilization -file $out/utilization.rpt
report_timing_summary -file $out/timing.rpt
write_bitstream -force $out/ccpu_basys3.bit
