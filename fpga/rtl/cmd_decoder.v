`timescale 1ns / 1ps
`default_nettype none

// Command decoder: the frames slip_rx unstuffs, CRC-16/CCITT-FALSE checked over payload || crc,
// decoded into the configuration registers the CCPU runs from. A frame that fails (CRC,
// stuffing, length, unknown type, value out of range) changes nothing and pulses cmd_error; an
// accepted one pulses cmd_ok with its sequence number.
module cmd_decoder #(
    parameter integer LASERS = 3,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer AGE_W = 24,
    parameter [7:0]   DEFAULT_MODE = 8'd1,
    parameter [7:0]   DEFAULT_GLITCH = 8'd4,
    parameter integer DEFAULT_TIMEOUT_US = 250_000
) (
    input  wire                            clk,
    input  wire                            rst,
    // slip_rx's strobes (at most one a clock)
    input  wire [7:0]                      in_data,
    input  wire                            in_data_valid,
    input  wire                            in_frame_end,
    input  wire                            in_bad_escape,
    input  wire                            in_aborted,

    output wire [7:0]                      mode,
    output wire [LASERS-1:0]               laser_mask,
    output wire [7:0]                      glitch_width,
    output wire [AGE_W-1:0]                timeout_us,
    output wire [LASERS*COUNTER_WIDTH-1:0] win_lo,
    output wire [LASERS*COUNTER_WIDTH-1:0] win_hi,
    output wire                            status_request,  // strobe: STATUS asked for
    output wire                            cmd_ok,          // strobe: a command was applied
    output wire                            cmd_error,       // strobe: a frame was refused
    output wire [7:0]                      last_seq
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */
    `include "frame_crc.vh"

    localparam integer W = COUNTER_WIDTH;
    localparam integer HDR = FRAME_HEADER_BYTES;  // type, seq: the body follows
    localparam integer FRAMING = FRAME_HEADER_BYTES + FRAME_CRC_BYTES;
    // the longest command, framed
    function automatic integer longest(input integer unused);
        begin
            longest = CCPU_CMD_STATUS_LEN;
            if (CCPU_CMD_SET_MODE_LEN > longest) longest = CCPU_CMD_SET_MODE_LEN;
            if (CCPU_CMD_SET_WINDOW_LEN > longest) longest = CCPU_CMD_SET_WINDOW_LEN;
            if (CCPU_CMD_SET_CONFIG_LEN > longest) longest = CCPU_CMD_SET_CONFIG_LEN;
            longest = longest + FRAMING;
        end
    endfunction
    localparam integer MAX_BYTES = longest(0);

    // ------------------------------------------------------------ state
    // One-hot: receiving bytes; an END closed a non-empty frame: classify it; classified: apply
    // it or refuse it, then start afresh. Each verdict is a strobe in the apply clock that is
    // also its registers' enable.
    localparam integer S_RECEIVE = 0, S_DECIDE = 1, S_APPLY = 2;
    localparam [2:0] RECEIVE = 3'b001 << S_RECEIVE, DECIDE = 3'b001 << S_DECIDE,
                     APPLY = 3'b001 << S_APPLY;
    reg  [2:0] state_reg = RECEIVE;
    reg  [2:0] state_next;
    wire       receiving = state_reg[S_RECEIVE];
    wire       deciding = state_reg[S_DECIDE];
    wire       applying = state_reg[S_APPLY];

    reg [7:0]  buf_mem [0:MAX_BYTES-1];
    // payload + crc bytes so far, one-hot (bit n: n bytes), so that the buffer's write enables
    // and the length checks are single bits
    localparam [MAX_BYTES:0] N_NONE = {{MAX_BYTES{1'b0}}, 1'b1};
    reg [MAX_BYTES:0] n_reg = N_NONE;
    reg        bad_reg = 1'b0;        // overflow or bad stuffing in this frame
    reg [15:0] crc_reg = FRAME_CRC_INIT;

    // an empty frame is idle line
    wire frame_closed = receiving && in_frame_end && (!n_reg[0] || bad_reg);

    always @(*) begin
        state_next = state_reg;
        case (1'b1)  // one-hot
            state_reg[S_RECEIVE]: if (frame_closed) state_next = DECIDE;
            state_reg[S_DECIDE]: state_next = APPLY;
            state_reg[S_APPLY]: state_next = RECEIVE;
            default: state_next = RECEIVE;
        endcase
        if (rst) state_next = RECEIVE;
    end

    always @(posedge clk) state_reg <= state_next;

    reg [7:0]              mode_reg = DEFAULT_MODE;
    reg [LASERS-1:0]       mask_reg = {LASERS{1'b1}};
    reg [7:0]              glitch_reg = DEFAULT_GLITCH;
    reg [AGE_W-1:0]        timeout_reg = DEFAULT_TIMEOUT_US[AGE_W-1:0];
    reg [LASERS*W-1:0]     lo_reg = {(LASERS*W){1'b0}};
    reg [LASERS*W-1:0]     hi_reg = {(LASERS*W){1'b0}};
    reg                    status_req_reg = 1'b0;
    reg                    ok_reg = 1'b0;
    reg                    err_reg = 1'b0;
    reg [7:0]              seq_reg = 8'd0;

    assign mode = mode_reg;
    assign laser_mask = mask_reg;
    assign glitch_width = glitch_reg;
    assign timeout_us = timeout_reg;
    assign win_lo = lo_reg;
    assign win_hi = hi_reg;
    assign status_request = status_req_reg;
    assign cmd_ok = ok_reg;
    assign cmd_error = err_reg;
    assign last_seq = seq_reg;

    // ------------------------------------------------------------ the frame in the buffer
    localparam integer N_STATUS = CCPU_CMD_STATUS_LEN + FRAMING;
    localparam integer N_MODE = CCPU_CMD_SET_MODE_LEN + FRAMING;
    localparam integer N_WINDOW = CCPU_CMD_SET_WINDOW_LEN + FRAMING;
    localparam integer N_CONFIG = CCPU_CMD_SET_CONFIG_LEN + FRAMING;
    // the buffer as one vector, byte n at 8n (the CRC bytes are checked through crc_reg, and
    // the mask byte holds LASERS bits)
    /* verilator lint_off UNUSEDSIGNAL */
    wire [8*MAX_BYTES-1:0] frame;
    genvar i;
    generate
        for (i = 0; i < MAX_BYTES; i = i + 1) begin : frame_bytes
            assign frame[8*i +: 8] = buf_mem[i];
        end
    endgenerate
    // the fields, where protocol/ccpu.toml puts them (bit offsets in the frame)
    localparam integer AT_MODE = 8 * (HDR + CCPU_CMD_SET_MODE_MODE_OFFSET);
    localparam integer AT_LASER = 8 * (HDR + CCPU_CMD_SET_WINDOW_LASER_OFFSET);
    localparam integer AT_LO = 8 * (HDR + CCPU_CMD_SET_WINDOW_LO_OFFSET);
    localparam integer AT_HI = 8 * (HDR + CCPU_CMD_SET_WINDOW_HI_OFFSET);
    localparam integer AT_MASK = 8 * (HDR + CCPU_CMD_SET_CONFIG_LASER_MASK_OFFSET);
    localparam integer AT_GLITCH = 8 * (HDR + CCPU_CMD_SET_CONFIG_GLITCH_WIDTH_OFFSET);
    localparam integer AT_TIMEOUT = 8 * (HDR + CCPU_CMD_SET_CONFIG_MOTOR_TIMEOUT_US_OFFSET);
    wire [7:0]  f_type = frame[0 +: 8];
    wire [7:0]  f_seq = frame[8 +: 8];
    wire [7:0]  f_mode = frame[AT_MODE +: 8];
    wire [7:0]  f_laser = frame[AT_LASER +: 8];
    wire [31:0] f_lo = frame[AT_LO +: 32];
    wire [31:0] f_hi = frame[AT_HI +: 32];
    wire [7:0]  f_mask = frame[AT_MASK +: 8];
    /* verilator lint_on UNUSEDSIGNAL */
    wire [7:0]  f_glitch = frame[AT_GLITCH +: 8];
    wire [31:0] f_timeout = frame[AT_TIMEOUT +: 32];

    // What the frame in the buffer would be, registered from the buffer, the count and the CRC
    // on every clock: they settle a clock after each byte, long before the frame's END arrives
    // (the next byte is at least a UART byte time away).
    reg              crc_zero_reg = 1'b0;
    reg              type_status_reg = 1'b0;  // each: type and length of that command
    reg              type_mode_reg = 1'b0;
    reg              type_window_reg = 1'b0;
    reg              type_config_reg = 1'b0;
    reg              mode_in_range_reg = 1'b0;
    reg [LASERS-1:0] win_laser_reg = {LASERS{1'b0}};  // one-hot: the window's laser
    reg              timeout_over_reg = 1'b0;         // beyond the age counter: saturate
    reg              type_ok_reg = 1'b0;              // a known command, its values in range
    integer l;
    always @(posedge clk) begin
        crc_zero_reg <= (crc_reg == 16'h0000);
        type_status_reg <= f_type == CCPU_CMD_STATUS_TYPE && n_reg[N_STATUS];
        type_mode_reg <= f_type == CCPU_CMD_SET_MODE_TYPE && n_reg[N_MODE];
        type_window_reg <= f_type == CCPU_CMD_SET_WINDOW_TYPE && n_reg[N_WINDOW];
        type_config_reg <= f_type == CCPU_CMD_SET_CONFIG_TYPE && n_reg[N_CONFIG];
        mode_in_range_reg <= (f_mode <= CCPU_MODE_TRACKING);
        for (l = 0; l < LASERS; l = l + 1) win_laser_reg[l] <= (f_laser == l[7:0]);
        timeout_over_reg <= (f_timeout > {{(32-AGE_W){1'b0}}, {AGE_W{1'b1}}});
        type_ok_reg <= type_status_reg || (type_mode_reg && mode_in_range_reg)
                       || (type_window_reg && win_laser_reg != 0) || type_config_reg;
    end

    // ------------------------------------------------------------ verdicts
    reg              is_status_reg = 1'b0;  // each: a good frame (CRC, stuffing, length) of that
    reg              is_mode_reg = 1'b0;    // command, in its apply clock
    reg              is_config_reg = 1'b0;
    reg [LASERS-1:0] is_window_reg = {LASERS{1'b0}};  // per laser
    reg              accepted_reg = 1'b0;   // any of them: the frame is applied

    // every command is at least type, seq and crc, so a command length implies 4 bytes or more
    wire good = deciding && !bad_reg && crc_zero_reg;
    always @(posedge clk) begin
        is_status_reg <= good && type_status_reg;
        is_mode_reg <= good && type_mode_reg && mode_in_range_reg;
        is_config_reg <= good && type_config_reg;
        is_window_reg <= (good && type_window_reg) ? win_laser_reg : {LASERS{1'b0}};
        accepted_reg <= good && type_ok_reg;
    end

    // the buffer, written through the one-hot index
    integer k;
    always @(posedge clk) begin
        for (k = 0; k < MAX_BYTES; k = k + 1) begin
            if (in_data_valid && n_reg[k]) buf_mem[k] <= in_data;
        end
    end

    // the windows: not reset, so the reset's fan-out stays off their enables
    always @(posedge clk) begin
        for (l = 0; l < LASERS; l = l + 1) begin
            if (is_window_reg[l]) begin
                lo_reg[l*W +: W] <= f_lo[W-1:0];
                hi_reg[l*W +: W] <= f_hi[W-1:0];
            end
        end
    end

    always @(posedge clk) begin
        // the verdicts are strobes in the apply clock, so the outputs take them directly
        status_req_reg <= is_status_reg;
        ok_reg <= accepted_reg;
        err_reg <= (applying && !accepted_reg) || (receiving && in_aborted);
        if (accepted_reg) seq_reg <= f_seq;
        // each register's enable is its own command's verdict (a strobe in the apply clock)
        if (is_mode_reg) mode_reg <= f_mode;
        if (is_config_reg) begin
            mask_reg <= f_mask[LASERS-1:0];
            glitch_reg <= f_glitch;
            timeout_reg <= timeout_over_reg ? {AGE_W{1'b1}} : f_timeout[AGE_W-1:0];
        end
        if (applying || (receiving && in_aborted)) begin
            // start afresh
            n_reg <= N_NONE;
            bad_reg <= 1'b0;
            crc_reg <= FRAME_CRC_INIT;
        end else if (receiving && (in_bad_escape || (in_data_valid && n_reg[MAX_BYTES]))) begin
            bad_reg <= 1'b1;
        end else if (receiving && in_data_valid) begin
            n_reg <= {n_reg[MAX_BYTES-1:0], 1'b0};
            crc_reg <= crc_byte(crc_reg, in_data);
        end
        // last, and only on the control registers: the reset stays off the data enables
        if (rst) begin
            n_reg <= N_NONE;
            bad_reg <= 1'b0;
            crc_reg <= FRAME_CRC_INIT;
            mode_reg <= DEFAULT_MODE;
            mask_reg <= {LASERS{1'b1}};
            glitch_reg <= DEFAULT_GLITCH;
            timeout_reg <= DEFAULT_TIMEOUT_US[AGE_W-1:0];
        end
    end

`ifdef FORMAL
    // Acts only on a frame whose length and CRC are right: a reference here counts each
    // frame's bytes and runs its own CRC over them; a command is applied (cmd_ok, or any
    // configuration register changing) only in the clock after a frame closed with no bad
    // stuffing, a CRC over payload || crc of zero, and exactly the byte count its type
    // needs. slip_rx's strobes are assumed a few clocks apart (they are a UART byte apart,
    // over 100 clocks): the decisions are registered from the buffer in two steps.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) assume (rst == !f_past_valid);
    wire f_strobe = in_data_valid || in_frame_end || in_bad_escape || in_aborted;
    always @(*) begin
        assume ((in_data_valid + in_frame_end + in_bad_escape + in_aborted) <= 1);
        if (rst) assume (!f_strobe);
    end
    reg [1:0] f_gap = 2'd3;   // clocks since the last strobe, up to 3
    always @(posedge clk) f_gap <= f_strobe ? 2'd0 : (f_gap == 2'd3) ? 2'd3 : f_gap + 2'd1;
    always @(*) if (f_strobe) assume (f_gap == 2'd3);

    reg [4:0]  f_n = 5'd0;          // data bytes in this frame (up to MAX_BYTES)
    reg [15:0] f_crc = FRAME_CRC_INIT;
    reg        f_bad = 1'b0;
    reg [7:0]  f_first = 8'd0;      // the type byte
    always @(posedge clk) begin
        if (rst || applying || (receiving && in_aborted)) begin
            f_n <= 5'd0;
            f_crc <= FRAME_CRC_INIT;
            f_bad <= 1'b0;
        end else if (receiving) begin
            if (in_bad_escape) f_bad <= 1'b1;
            if (in_data_valid) begin
                if (f_n == 5'd0) f_first <= in_data;
                if (f_n == MAX_BYTES[4:0]) f_bad <= 1'b1;
                else begin
                    f_n <= f_n + 5'd1;
                    f_crc <= crc_byte(f_crc, in_data);
                end
            end
        end
    end
    function [4:0] f_len_of(input [7:0] t);
        case (t)
            CCPU_CMD_STATUS_TYPE: f_len_of = CCPU_CMD_STATUS_LEN[4:0] + 5'd4;
            CCPU_CMD_SET_MODE_TYPE: f_len_of = CCPU_CMD_SET_MODE_LEN[4:0] + 5'd4;
            CCPU_CMD_SET_WINDOW_TYPE: f_len_of = CCPU_CMD_SET_WINDOW_LEN[4:0] + 5'd4;
            CCPU_CMD_SET_CONFIG_TYPE: f_len_of = CCPU_CMD_SET_CONFIG_LEN[4:0] + 5'd4;
            default: f_len_of = 5'd31;  // no such command: no length is right
        endcase
    endfunction
    // the frame that closed, judged when it closes
    reg f_closed_good = 1'b0;
    always @(posedge clk) if (frame_closed)
        f_closed_good <= !f_bad && f_crc == 16'h0000 && f_n == f_len_of(f_first);

    localparam integer F_CFG_W = 8 + LASERS + 8 + AGE_W + 2 * LASERS * W + 8;
    wire [F_CFG_W-1:0] f_cfg = {mode, laser_mask, glitch_width, timeout_us, win_lo, win_hi,
                                last_seq};
    reg  [F_CFG_W-1:0] f_cfg_q = {F_CFG_W{1'b0}};
    always @(posedge clk) f_cfg_q <= f_cfg;
    wire f_changed = f_cfg != f_cfg_q;
    // applying is the clock after DECIDE; the registers and cmd_ok change on the next edge
    reg f_applied = 1'b0;
    always @(posedge clk) f_applied <= applying;
    reg f_rst_q = 1'b1;
    always @(posedge clk) f_rst_q <= rst;
    always @(*) if (f_past_valid && !f_rst_q) begin
        if (cmd_ok || status_request || f_changed) assert (f_applied && f_closed_good);
    end
    // the reference against the registers it is independent of (what induction needs)
    always @(*) if (f_past_valid) begin
        assert (state_reg == RECEIVE || state_reg == DECIDE || state_reg == APPLY);
        assert (crc_reg == f_crc);
        assert (bad_reg == f_bad);
        assert (n_reg == ({{MAX_BYTES{1'b0}}, 1'b1} << f_n));
        assert (f_n <= MAX_BYTES[4:0]);
        if (f_n != 5'd0) assert (buf_mem[0] == f_first);
        if (!receiving) assert (f_gap != 2'd0 || !f_strobe);
    end
    always @(*) cover (f_past_valid && cmd_ok);
`endif

endmodule

`default_nettype wire
