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

`ifdef FORMAL
    // The line comes from a reference transmitter (clean 8N1 bytes of DIVIDER clocks a bit, any
    // byte, any idle time between them); rxd reaches line_reg two clocks later. Every sample
    // is taken at clock DIVIDER/2 of its bit (its middle), of the bit bit_reg names, and each
    // byte comes out once, unchanged, with no framing error. The reset is at the start only:
    // a reset inside a byte would resynchronise on a data bit, which no property here covers.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) assume (rst == !f_past_valid);

    localparam [DIV_W-1:0] F_MID = DIVIDER[DIV_W:1];  // a bit's middle clock
    localparam [DIV_W-1:0] F_LAST = DIVIDER[DIV_W-1:0] - 1'b1;
    wire [7:0] f_any_byte = $anyseq;
    wire       f_any_go = $anyseq;
    reg        f_sending = 1'b0;
    reg [3:0]  f_bit = 4'd0;          // 0 start, 1..8 data, 9 stop
    reg [DIV_W-1:0] f_cnt = 0;        // clock within the bit
    reg [7:0]  f_byte = 8'd0;
    wire [9:0] f_frame = {1'b1, f_byte, 1'b0};
    wire       f_line = f_sending ? f_frame[f_bit] : 1'b1;
    always @(*) assume (rxd == f_line);
    always @(posedge clk) begin
        if (!f_sending) begin
            if (f_any_go) begin
                f_sending <= 1'b1;
                f_bit <= 4'd0;
                f_cnt <= 0;
                f_byte <= f_any_byte;
            end
        end else if (f_cnt == F_LAST) begin
            f_cnt <= 0;
            if (f_bit == 4'd9) f_sending <= 1'b0;
            else f_bit <= f_bit + 4'd1;
        end else begin
            f_cnt <= f_cnt + 1'b1;
        end
    end
    // the transmitter two clocks ago: what line_reg shows now
    reg             f_line_d1 = 1'b1, f_line_d2 = 1'b1;
    reg             f_sending_d1 = 1'b0, f_sending_d2 = 1'b0;
    reg [3:0]       f_bit_d1 = 4'd0, f_bit_d2 = 4'd0;
    reg [DIV_W-1:0] f_cnt_d1 = 0, f_cnt_d2 = 0;
    reg [7:0]       f_byte_d1 = 8'd0, f_byte_d2 = 8'd0;
    always @(posedge clk) begin
        {f_line_d1, f_sending_d1, f_bit_d1, f_cnt_d1, f_byte_d1} <=
            {f_line, f_sending, f_bit, f_cnt, f_byte};
        {f_line_d2, f_sending_d2, f_bit_d2, f_cnt_d2, f_byte_d2} <=
            {f_line_d1, f_sending_d1, f_bit_d1, f_cnt_d1, f_byte_d1};
    end
    always @(*) begin
        assert (meta_reg == f_line_d1);
        assert (line_reg == f_line_d2);
        assert (f_cnt <= F_LAST && f_bit <= 4'd9);
        assert (f_cnt_d2 <= F_LAST && f_bit_d2 <= 4'd9);
    end

    // the sample point, both ways: a sample is taken exactly at each bit's middle clock
    wire f_sample = (bit_reg != 4'd0) && div_zero_reg;
    wire f_mid = f_sending_d2 && (f_cnt_d2 == F_MID);
    always @(*) if (f_past_valid) begin
        assert (f_sample == f_mid);
        if (f_sample) assert (bit_reg == f_bit_d2 + 4'd1);
    end
    // each byte once and unchanged, never a framing error
    reg [7:0] f_expect = 8'd0;
    always @(posedge clk) if (f_sample && bit_reg == 4'd10) f_expect <= f_byte_d2;
    always @(*) begin
        assert (!framing_error);
        if (valid) assert (data == f_expect);
    end
    // the receiver's counters against the transmitter (what induction needs); div_zero_reg is
    // div_reg == 0 while a byte is in (its shadow)
    wire       f_after_mid = f_cnt_d2 > F_MID;
    wire [3:0] f_sampled = (f_bit_d2 == 4'd0) ? 4'd0 : f_after_mid ? f_bit_d2 : f_bit_d2 - 4'd1;
    wire [3:0] f_data_bits = (f_sampled > 4'd8) ? 4'd8 : f_sampled;
    wire [7:0] f_got = shift_reg >> (4'd8 - f_data_bits);
    wire [7:0] f_want = f_byte_d2 & ((8'd1 << f_data_bits) - 8'd1);
    wire       f_rx_idle = !f_sending_d2 || (f_bit_d2 == 4'd0 && f_cnt_d2 == 0)
                           || (f_bit_d2 == 4'd9 && f_after_mid);
    always @(*) if (f_past_valid) begin
        if (bit_reg != 4'd0) assert (div_zero_reg == (div_reg == 0));
        assert ((bit_reg == 4'd0) == f_rx_idle);
        if (!f_rx_idle) begin
            assert (bit_reg == f_bit_d2 + (f_after_mid ? 4'd2 : 4'd1));
            assert (div_reg == (f_after_mid ? DIVIDER[DIV_W-1:0] + F_MID - f_cnt_d2
                                            : F_MID - f_cnt_d2));
            if (f_data_bits != 4'd0) assert (f_got == f_want);
        end
    end

    reg [1:0] f_bytes = 2'd0;
    always @(posedge clk) if (valid && f_bytes != 2'd3) f_bytes <= f_bytes + 2'd1;
    always @(*) cover (f_bytes == 2'd2);
`endif

endmodule

`default_nettype wire
