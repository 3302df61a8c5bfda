`timescale 1ns / 1ps
`default_nettype none

// UART receiver, 8N1, LSB first: the line is synchronised, a start bit is confirmed at its
// middle, and every bit is sampled at its middle. A low stop bit drops the byte and pulses
// framing_error.
module uart_rx #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer BAUD = 1_000_000
) (
    input  wire       clk,
    input  wire       rst,
    input  wire       rxd,
    output wire [7:0] data,
    output wire       valid,          // one-clock strobe with a received byte
    output wire       framing_error   // one-clock strobe
);

    localparam integer DIVIDER = (CLK_HZ + BAUD / 2) / BAUD;
    localparam integer DIV_W = $clog2(DIVIDER + 1);
    localparam [DIV_W-1:0] FULL_BIT = DIVIDER[DIV_W-1:0] - 1'b1;
    localparam [DIV_W-1:0] HALF_BIT = DIVIDER[DIV_W:1] - 1'b1;

    reg             meta_reg = 1'b1;
    reg             line_reg = 1'b1;
    reg [DIV_W-1:0] div_reg = {DIV_W{1'b0}};
    reg [3:0]       bit_reg = 4'd0;    // 0 idle, 1 start, 2..9 data, 10 stop
    reg [7:0]       shift_reg = 8'd0;
    reg [7:0]       data_reg = 8'd0;
    reg             valid_reg = 1'b0;
    // div_reg is 0, registered with each count so that the wide test is off the enables
    reg             div_zero_reg = 1'b0;
    reg             ferr_reg = 1'b0;

    assign data = data_reg;
    assign valid = valid_reg;
    assign framing_error = ferr_reg;

    always @(posedge clk) begin
        meta_reg <= rxd;
        line_reg <= meta_reg;
    end

    always @(posedge clk) begin
        valid_reg <= 1'b0;
        ferr_reg <= 1'b0;
        if (rst) begin
            bit_reg <= 4'd0;
        end else if (bit_reg == 4'd0) begin
            if (!line_reg) begin
                bit_reg <= 4'd1;
                div_reg <= HALF_BIT;
                div_zero_reg <= (HALF_BIT == 0);
            end
        end else if (!div_zero_reg) begin
            div_reg <= div_reg - 1'b1;
            div_zero_reg <= (div_reg == 1);
        end else begin
            div_reg <= FULL_BIT;
            div_zero_reg <= (FULL_BIT == 0);
            if (bit_reg == 4'd1) begin
                bit_reg <= line_reg ? 4'd0 : 4'd2;  // a glitch, not a start bit
            end else if (bit_reg == 4'd10) begin
                bit_reg <= 4'd0;
                data_reg <= shift_reg;
                valid_reg <= line_reg;
                ferr_reg <= ~line_reg;
            end else begin
                shift_reg <= {line_reg, shift_reg[7:1]};
                bit_reg <= bit_reg + 4'd1;
            end
        end
    end

endmodule

`default_nettype wire
