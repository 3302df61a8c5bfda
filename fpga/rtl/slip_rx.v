`timescale 1ns / 1ps
`default_nettype none

// SLIP receiver (protocol/framing.toml): uart_rx bytes in, unstuffed frame bytes out, each
// event a one-clock strobe two clocks after its byte. A frame's bytes arrive as `data`
// strobes and its END as `frame_end`; an escape not followed by ESC_END or ESC_ESC is
// `bad_escape` (the frame is spoiled), and ESC then END is `aborted` (the frame ends refused).
// An END inside an escape does not end the frame cleanly, so it is never a frame_end.
module slip_rx (
    input  wire       clk,
    input  wire       rst,
    input  wire [7:0] rx_data,     // held from rx_valid until the next byte (uart_rx)
    input  wire       rx_valid,

    output wire [7:0] data,
    output wire       data_valid,
    output wire       frame_end,
    output wire       bad_escape,
    output wire       aborted
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    // S_ESCAPE: the byte before was ESC
    localparam S_BYTE = 1'b0, S_ESCAPE = 1'b1;
    reg state_reg = S_BYTE;
    reg state_next;

    // rx_data holds each byte until the next one (uart_rx's data register), so its SLIP codes
    // are compared into registers first and the byte is classified from them a clock later
    reg rx_valid_q = 1'b0;
    reg code_end_q = 1'b0;
    reg code_esc_q = 1'b0;
    reg code_esc_end_q = 1'b0;
    reg code_esc_esc_q = 1'b0;
    always @(posedge clk) begin
        rx_valid_q <= rx_valid;
        code_end_q <= (rx_data == SLIP_END);
        code_esc_q <= (rx_data == SLIP_ESC);
        code_esc_end_q <= (rx_data == SLIP_ESC_END);
        code_esc_esc_q <= (rx_data == SLIP_ESC_ESC);
    end
    wire       escaped = state_reg == S_ESCAPE;
    wire [7:0] unstuffed = code_esc_end_q ? SLIP_END : SLIP_ESC;
    wire       bad = escaped && (code_end_q || (!code_esc_end_q && !code_esc_esc_q));
    wire       plain = !escaped && (code_end_q || code_esc_q);  // END or ESC: a code, not data

    // each byte's verdict, registered (bytes are a UART byte time apart, so the state has
    // settled by the next one): a receiver's enables start at registers
    reg       data_q = 1'b0;
    reg [7:0] byte_q = 8'd0;
    reg       end_q = 1'b0;
    reg       esc_q = 1'b0;    // ESC outside an escape
    reg       bad_q = 1'b0;
    reg       abort_q = 1'b0;
    always @(posedge clk) begin
        byte_q <= escaped ? unstuffed : rx_data;
        data_q <= rx_valid_q && !plain && !bad;
        end_q <= rx_valid_q && !escaped && code_end_q;
        esc_q <= rx_valid_q && !escaped && code_esc_q;
        bad_q <= rx_valid_q && bad && !code_end_q;
        abort_q <= rx_valid_q && bad && code_end_q;
        if (rst) begin
            data_q <= 1'b0;
            end_q <= 1'b0;
            esc_q <= 1'b0;
            bad_q <= 1'b0;
            abort_q <= 1'b0;
        end
    end
    assign data = byte_q;
    assign data_valid = data_q;
    assign frame_end = end_q;
    assign bad_escape = bad_q;
    assign aborted = abort_q;

    always @(*) begin
        state_next = state_reg;
        if (esc_q) state_next = S_ESCAPE;
        else if (data_q || bad_q || abort_q) state_next = S_BYTE;
        if (rst) state_next = S_BYTE;
    end

    always @(posedge clk) state_reg <= state_next;

`ifdef FORMAL
    // Against a reference decoder of the same bytes: each output comes two clocks after its
    // byte and says what the byte was. A frame_end is only an END outside an escape; ESC then
    // ESC_END / ESC_ESC is the data byte END / ESC; ESC then anything else is bad_escape
    // (aborted when it is END); any other byte outside an escape is itself, as data. Any
    // bytes, any reset; bytes at least three clocks apart, held in rx_data until the next (as
    // uart_rx gives them: a byte is ten bit times), so the state has settled for each byte.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);
    reg [1:0] f_valid_q = 2'd0;   // rx_valid one and two clocks ago
    always @(posedge clk) f_valid_q <= {f_valid_q[0], rx_valid};
    always @(*) if (rx_valid) assume (f_valid_q == 2'd0);
    always @(posedge clk) if (f_past_valid && !rx_valid) assume (rx_data == $past(rx_data));

    reg       f_esc = 1'b0;       // the reference: the byte before was an ESC outside an escape
    reg       f_esc_q = 1'b0;     // f_esc before the byte now coming out
    reg [7:0] f_byte_q1 = 8'd0, f_byte_q2 = 8'd0;
    reg       f_rst_q = 1'b1;
    always @(posedge clk) begin
        f_byte_q1 <= rx_data;
        f_byte_q2 <= f_byte_q1;
        f_rst_q <= rst;
        f_esc_q <= f_esc;
        if (rst) f_esc <= 1'b0;
        else if (f_valid_q[0]) f_esc <= !f_esc && (f_byte_q1 == SLIP_ESC);
    end
    wire [7:0] f_b = f_byte_q2;
    wire       f_event = f_valid_q[1] && !f_rst_q;
    wire       f_good_escape = f_b == SLIP_ESC_END || f_b == SLIP_ESC_ESC;
    always @(*) if (f_past_valid) begin
        assert (frame_end == (f_event && !f_esc_q && f_b == SLIP_END));
        assert (aborted == (f_event && f_esc_q && f_b == SLIP_END));
        assert (bad_escape == (f_event && f_esc_q && !f_good_escape && f_b != SLIP_END));
        assert (data_valid == (f_event && (f_esc_q ? f_good_escape
                                                   : (f_b != SLIP_END && f_b != SLIP_ESC))));
        if (data_valid)
            assert (data == (!f_esc_q ? f_b : (f_b == SLIP_ESC_END) ? SLIP_END : SLIP_ESC));
        // the state is the reference's (its shadow) once no byte is on its way
        if (f_valid_q == 2'd0) assert ((state_reg == S_ESCAPE) == f_esc);
    end
    always @(*) cover (f_past_valid && data_valid && data == SLIP_END);
`endif

endmodule

`default_nettype wire
