`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for photo_capture: a free-running step generator stands in for the active
// motor (a step every STEP_CLKS clocks, count incrementing), clock generated here.
module tb_photo_capture #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer STEP_CLKS = 10,
    parameter integer TIME_W = 16,
    parameter integer WIDTH_W = 8
) (
    input  wire        rst,
    input  wire        clear,
    input  wire        accept,
    input  wire        pd,
    input  wire        shift,
    input  wire [27:0] shift_in,
    output wire [27:0] shift_out,
    output reg  [31:0] count,
    output reg  [TIME_W-1:0] since_step,
    output wire        busy,
    output wire        hit,
    output wire [2:0]  pulses,
    output wire [31:0] rise_count,
    output wire [WIDTH_W-1:0] width,
    output wire [31:0] fall_count,
    output wire [TIME_W-1:0] rise_dt,
    output wire [TIME_W-1:0] rise_span,
    output wire [TIME_W-1:0] fall_dt,
    output wire [TIME_W-1:0] fall_span,
    output reg         clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    reg [15:0] phase = 16'd0;
    reg        pd_q = 1'b0;   // the input a clock late: the edges a clock ahead from the input
    wire       step = (phase == STEP_CLKS - 1);
    initial begin
        count = 32'd0;
        since_step = {{(TIME_W-1){1'b0}}, 1'b1};  // as if a step had just happened before cycle 0
    end
    always @(posedge clk) begin
        pd_q <= pd;
        phase <= step ? 16'd0 : phase + 16'd1;
        if (step) count <= count + 32'd1;
        // saturating, as in ccpu_top
        if (step) since_step <= {{(TIME_W-1){1'b0}}, 1'b1};
        else if (since_step != {TIME_W{1'b1}}) since_step <= since_step + 1'b1;
    end

    photo_capture #(.COUNTER_WIDTH(32), .TIME_W(TIME_W), .WIDTH_W(WIDTH_W)) dut (
        .clk(clk), .rst(rst), .clear(clear), .accept(accept),
        .pd_rise_next(pd & ~pd_q), .pd_fall_next(~pd & pd_q), .count(count), .step(step),
        .since_step(since_step), .shift(shift), .shift_in(shift_in), .shift_out(shift_out),
        .busy(busy), .hit(hit), .pulses(pulses),
        .rise_count(rise_count), .width(width), .fall_count(fall_count), .rise_dt(rise_dt),
        .rise_span(rise_span), .fall_dt(fall_dt), .fall_span(fall_span)
    );
endmodule

`default_nettype wire
