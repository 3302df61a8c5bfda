`timescale 1ns / 1ps
`default_nettype none

// Quadrature decoder for conditioned encoder channels A and B. 4x mode counts every edge of
// both channels (5126 lines -> 20504 counts/rev); X2_XOR=1 counts rising edges of A^B, the
// thesis's XOR doubling (10252 counts/rev). A transition where both channels change in one clock
// is illegal: it is flagged and not counted. Outputs are registered (one clock after the input
// changes); ccpu_top delays the photodiode and beam-break edges by the same clock.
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
    reg step_reg = 1'b0;
    // The direction is kept inverted: the angle counter's adders add ~up to every bit above the
    // lowest, and so take this register itself. It starts at 0 (up), as iCE40 flip-flops do (an
    // initial 1 is made with inverters); up means nothing before the first step anyway.
    reg dn_reg = 1'b0;
    reg illegal_reg = 1'b0;

    wire a_changed = a ^ a_reg;
    wire b_changed = b ^ b_reg;
    wire single = a_changed ^ b_changed;
    wire xor_rise = (a ^ b) & ~(a_reg ^ b_reg);

    assign step = step_reg;
    assign up = ~dn_reg;
    assign illegal = illegal_reg;

    always @(posedge clk) begin
        a_reg <= a;
        b_reg <= b;
        step_reg <= ~rst & (X2_XOR != 0 ? xor_rise & single : single);
        dn_reg <= ~(a ^ b_reg);
        illegal_reg <= a_changed & b_changed & ~rst;
    end

`ifdef FORMAL
    // Against the channels' own history: a step is exactly one channel changing, in the
    // direction of the Gray sequence 00 -> 10 -> 11 -> 01 (A leads B: up); both changing is
    // flagged illegal and is not a step; no change is neither. Any input sequence, any reset.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);

    reg f_rst_last = 1'b1;   // the reset was high last clock
    always @(posedge clk) f_rst_last <= rst;
    // the inputs registered twice: a step at n is the change from n-2 to n-1
    reg f_a1 = 1'b0, f_b1 = 1'b0, f_a2 = 1'b0, f_b2 = 1'b0;
    always @(posedge clk) {f_a1, f_b1, f_a2, f_b2} <= {a, b, f_a1, f_b1};
    wire f_a_moved = f_a1 != f_a2;
    wire f_b_moved = f_b1 != f_b2;
    // forward when the channel that moved now differs from (A) / equals (B) the other one
    wire f_forward = f_a_moved ? (f_a1 != f_b1) : (f_a1 == f_b1);
    wire f_xor_rise = (f_a1 ^ f_b1) && !(f_a2 ^ f_b2);

    always @(*) begin
        assert (a_reg == f_a1 && b_reg == f_b1);  // the decoder's view of the last inputs
        assert (!(step && illegal));
        if (f_rst_last) assert (!step && !illegal);
        if (!f_rst_last) begin
            assert (illegal == (f_a_moved && f_b_moved));
            if (X2_XOR == 0) assert (step == (f_a_moved != f_b_moved));
            else assert (step == ((f_a_moved != f_b_moved) && f_xor_rise));
            if (step) assert (up == f_forward);
        end
    end
    always @(*) begin
        cover (!f_rst_last && step && up);
        cover (!f_rst_last && step && !up);
        cover (!f_rst_last && illegal);
    end
`endif

endmodule

`default_nettype wire
