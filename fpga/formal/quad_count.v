`default_nettype none

// Formal harness: one motor's decoder and angle counter, wired as in ccpu_top, so that the
// count's properties are stated against the encoder channels. Any channels, beam-breaks,
// ticks and timeout, any reset.
module quad_count #(
    parameter integer X2_XOR = 0
) (
    input wire        clk,
    input wire        rst,
    input wire        a,
    input wire        b,
    input wire        beam_rise,
    input wire        tick_us,
    input wire [23:0] timeout_us
);
    wire        step, up, illegal;
    wire [31:0] count;
    /* the counter's other outputs are not looked at here */
    wire [31:0] rev_count;
    wire        zeroed, rev_valid, stalled;

    quad_decoder #(.X2_XOR(X2_XOR)) dec (
        .clk(clk), .rst(rst), .a(a), .b(b), .step(step), .up(up), .illegal(illegal)
    );
    angle_counter #(.COUNTER_WIDTH(32), .AGE_W(24)) ctr (
        .clk(clk), .rst(rst), .step(step), .up(up), .beam_rise(beam_rise), .tick_us(tick_us),
        .timeout_us(timeout_us), .count(count), .rev_count(rev_count), .zeroed(zeroed),
        .rev_valid(rev_valid), .stalled(stalled)
    );

    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    // between beam-breaks and resets the count moves by at most one, and only on a step
    // (whose direction the decoder's own properties tie to the channels); an illegal
    // transition leaves it where it was
    always @(posedge clk) if (f_past_valid && !$past(rst) && !$past(beam_rise)) begin
        assert (count - $past(count) == ($past(step) ? ($past(up) ? 32'd1 : 32'hFFFF_FFFF)
                                                     : 32'd0));
        if ($past(illegal)) assert (count == $past(count));
    end
    always @(*) cover (f_past_valid && count == 32'hFFFF_FFFF);
endmodule

`default_nettype wire
