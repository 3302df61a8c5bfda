`timescale 1ns / 1ps
`default_nettype none

// One registered copy of the reset, for one block. ccpu_top gives each block its own copy so
// that no single net carries the reset across the chip (on the iCE40 the global buffers are
// taken). keep_hierarchy stops yosys from merging the copies back into one flip-flop, which it
// does to identical registers. A copy follows rst a clock later. It starts at 0: every register
// starts at its initial value anyway, and an iCE40 flip-flop that starts at 1 is stored
// inverted, with a LUT on its output.
(* keep_hierarchy *)
module reset_copy (
    input  wire clk,
    input  wire rst,
    output wire rst_out
);
    reg rst_reg = 1'b0;
    always @(posedge clk) rst_reg <= rst;
    assign rst_out = rst_reg;
endmodule

`default_nettype wire
