`timescale 1ns / 1ps
`default_nettype none

// Quadrature decoder for conditioned encoder channels A and B. 4x mode counts every edge of
// both channels (5126 lines -> 20504 counts/rev); X2_XOR=1 counts rising edges of A^B, the
// thesis's XOR doubling (10252 counts/rev). A transition where both channels change in one clock
// is illegal: it is flagged and not counted. Outputs are combinational so that a step lines up
// with photodiode edges conditioned through the same input filter.
module quad_decoder #(
    parameter integer X2_XOR = 0
) (
    input  wire clk,
    input  wire rst,
    input  wire a,
    input  wire b,
    output wire step,     // one count this clock
    output wire up,       // direction of that count: 1 when A leads B
    output wire illegal   // both channels changed in one clock
);

    reg a_reg = 1'b0;
    reg b_reg = 1'b0;

    always @(posedge clk) begin
        a_reg <= a;
        b_reg <= b;
    end

    wire a_changed = a ^ a_reg;
    wire b_changed = b ^ b_reg;
    wire single = a_changed ^ b_changed;
    wire xor_rise = (a ^ b) & ~(a_reg ^ b_reg);

    assign up = a ^ b_reg;
    assign illegal = a_changed & b_changed & ~rst;
    assign step = ~rst & (X2_XOR != 0 ? xor_rise & single : single);

endmodule

`default_nettype wire
