`timescale 1ns / 1ps
`default_nettype none

// UART transmitter: 8 data bits, no parity, one stop bit, LSB first, with a valid/ready input.
module uart_tx #(
    parameter integer CLK_HZ = 48_000_000,
    parameter integer BAUD = 1_000_000
) (
    input  wire       clk,
    input  wire       rst,

    // byte stream in: a byte is taken on a clock where in_valid and in_ready are both high
    input  wire [7:0] in_data,
    input  wire       in_valid,
    output wire       in_ready,

    // serial line, idle high
    output wire       txd,
    output wire       busy
);

    // Clocks per bit, rounded to nearest; the error is at most half a clock per bit.
    localparam integer DIVIDER = (CLK_HZ + BAUD / 2) / BAUD;
    localparam integer DIV_W = $clog2(DIVIDER + 1);

    reg [DIV_W-1:0] div_reg = 0;
    reg [3:0]       bits_reg = 4'd0;     // bits still to send, start and stop included
    reg [8:0]       shift_reg = 9'h1FF;  // {stop, data[7:0]}: the next bits, LSB first
    reg             txd_reg = 1'b1;
    reg             idle_reg = 1'b1;     // bits_reg == 0, registered for the ready chain
    // div_reg is 0 (the bit's last clock), registered with each count so that the wide test is
    // off the counter's and the shift register's enables
    localparam      BIT_IS_ONE_CLOCK = (DIVIDER == 1);
    reg             bit_end_reg = 1'b0;

    assign in_ready = idle_reg;
    assign txd = txd_reg;
    assign busy = !idle_reg;

    always @(posedge clk) begin
        if (rst) begin
            bits_reg <= 4'd0;
            idle_reg <= 1'b1;
            div_reg <= 0;
            bit_end_reg <= 1'b0;
            txd_reg <= 1'b1;
        end else if (idle_reg) begin
            if (in_valid) begin
                shift_reg <= {1'b1, in_data};
                bits_reg <= 4'd10;
                idle_reg <= 1'b0;
                div_reg <= DIVIDER[DIV_W-1:0] - 1'b1;
                bit_end_reg <= BIT_IS_ONE_CLOCK;
                txd_reg <= 1'b0;
            end
        end else if (!bit_end_reg) begin
            div_reg <= div_reg - 1'b1;
            bit_end_reg <= (div_reg == 1);
        end else begin
            div_reg <= DIVIDER[DIV_W-1:0] - 1'b1;
            bit_end_reg <= BIT_IS_ONE_CLOCK;
            bits_reg <= bits_reg - 4'd1;
            idle_reg <= (bits_reg == 4'd1);
            shift_reg <= {1'b1, shift_reg[8:1]};
            txd_reg <= shift_reg[0];  // 1s shift in, so the stop bit and idle follow the data
        end
    end

`ifdef FORMAL
    // The line against a reference transmitter: after a byte is taken, each of its ten bits
    // (start, data LSB first, stop) is on txd for exactly DIVIDER clocks, and the next byte
    // is taken on the clock after the stop bit's last (docs/ccpu.md, Formal proofs).
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);

    reg             f_busy = 1'b0;
    reg [3:0]       f_bit = 4'd0;     // bit on the line: 0 start, 1..8 data, 9 stop
    reg [DIV_W-1:0] f_div = 0;        // clocks of that bit already on the line
    reg [7:0]       f_byte = 8'd0;
    always @(posedge clk) begin
        if (rst) begin
            f_busy <= 1'b0;
        end else if (in_valid && in_ready) begin
            f_busy <= 1'b1;
            f_bit <= 4'd0;
            f_div <= 0;
            f_byte <= in_data;
        end else if (f_busy) begin
            if (f_div == DIVIDER[DIV_W-1:0] - 1'b1) begin
                f_div <= 0;
                f_bit <= f_bit + 4'd1;
                if (f_bit == 4'd9) f_busy <= 1'b0;
            end else begin
                f_div <= f_div + 1'b1;
            end
        end
    end
    wire [9:0]  f_frame = {1'b1, f_byte, 1'b0};
    wire [17:0] f_shift = {9'h1FF, 1'b1, f_byte} >> f_bit;  // what shift_reg has left to send

    always @(*) begin
        assert (txd == (f_busy ? f_frame[f_bit] : 1'b1));
        assert (in_ready == !f_busy);
        assert (busy == f_busy);
    end
    // the shadows: idle_reg is bits_reg == 0, bit_end_reg is div_reg == 0 while a byte is out
    always @(*) begin
        assert (idle_reg == (bits_reg == 4'd0));
        if (!idle_reg) assert (bit_end_reg == (div_reg == 0));
    end
    // the state the line is made from, in step with the reference (what induction needs)
    always @(*) if (f_busy) begin
        assert (f_bit <= 4'd9);
        assert (f_div < DIVIDER[DIV_W-1:0]);
        assert (bits_reg == 4'd10 - f_bit);
        assert (div_reg == DIVIDER[DIV_W-1:0] - 1'b1 - f_div);
        assert (shift_reg == f_shift[8:0]);
    end
    

    // two whole bytes, back to back, with no reset between them
    reg [1:0] f_sent = 2'd0;
    always @(posedge clk) begin
        if (rst) f_sent <= 2'd0;
        else if (f_busy && f_bit == 4'd9 && f_div == DIVIDER[DIV_W-1:0] - 1'b1 && f_sent != 2'd3)
            f_sent <= f_sent + 2'd1;
    end
    always @(*) cover (f_sent == 2'd2);
`endif

endmodule

`default_nettype wire
