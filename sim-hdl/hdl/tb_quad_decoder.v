`timescale 1ns / 1ps
`default_nettype none

// Bench wrapper for quad_decoder feeding an up/down count, clock generated here.
module tb_quad_decoder #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer X2_XOR = 0
) (
    input  wire        rst,
    input  wire        a,
    input  wire        b,
    output reg  [31:0] count,
    output reg  [31:0] illegal_count,
    output wire        step,
    output wire        up,
    output reg         clk
);
    localparam real HALF_PERIOD_NS = 500_000_000.0 / CLK_HZ;
    initial clk = 1'b0;
    always #(HALF_PERIOD_NS) clk = ~clk;

    wire illegal;
    quad_decoder #(.X2_XOR(X2_XOR)) dut (
        .clk(clk), .rst(rst), .a(a), .b(b), .step(step), .up(up), .illegal(illegal)
    );

    initial begin
        count = 32'd0;
        illegal_count = 32'd0;
    end
    always @(posedge clk) begin
        if (rst) begin
            count <= 32'd0;
            illegal_count <= 32'd0;
        end else begin
            if (step) count <= up ? count + 32'd1 : count - 32'd1;
            if (illegal) illegal_count <= illegal_count + 32'd1;
        end
    end
endmodule

`default_nettype wire
