`timescale 1ns / 1ps
`default_nettype none

// CCPU: the central control and processing unit of the rotating-laser system (docs/ccpu.md).
// Conditions every asynchronous input, decodes the three encoders, keeps per-motor angle
// counters, captures photodiode edges against the active laser's counter with clock timing for
// interpolation, sequences the lasers, and reports CAPTURE and STATUS frames over the UART while
// taking commands back on the same UART.
module ccpu_top #(
    parameter integer LASERS = 3,
    parameter integer PHOTOS = 4,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer CLK_HZ = 48_000_000,
    parameter integer BAUD = 1_000_000,
    parameter integer X2_XOR = 0,
    parameter integer COUNTS_PER_REV = 20504,
    parameter integer STATUS_PERIOD_US = 100_000,
    parameter integer DEFAULT_TIMEOUT_US = 250_000,
    parameter integer DEFAULT_GLITCH = 4,
    parameter integer DRAIN_STEPS = 1024
) (
    input  wire              clk,
    input  wire              rst,

    // transmitter: encoders and beam-break sensors per motor, laser power per laser
    input  wire [LASERS-1:0] enc_a,
    input  wire [LASERS-1:0] enc_b,
    input  wire [LASERS-1:0] beam,
    output wire [LASERS-1:0] laser_en,

    // receiver: photodiode comparators
    input  wire [PHOTOS-1:0] photo,

    // host UART
    input  wire              rxd,
    output wire              txd,

    // health, for LEDs: a motor is ok when it has a beam-break within the timeout
    output wire [LASERS-1:0] motor_ok
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    localparam integer W = COUNTER_WIDTH;
    localparam integer AI = $clog2(LASERS);
    localparam integer AGE_W = 24;
    localparam integer TIME_W = 12;  // dt/span saturate at 4095 clocks (85 us at 48 MHz)
    localparam integer WIDTH_W = 8;  // pulse widths past 255 steps (4.5 deg) are not kept
    localparam integer IN_W = 3 * LASERS + PHOTOS;
    localparam integer US_DIV = CLK_HZ / 1_000_000;
    localparam integer CAP_BYTES = CCPU_CAPTURE_LEN;
    localparam integer STAT_BYTES = CCPU_STATUS_LEN;

    // ------------------------------------------------------------ reset
    // The reset, registered once per block that uses it (reg_copy): each copy drives one
    // block, so no single net carries it across the chip (the iCE40's global buffers are taken
    // by the clock and the widest enables). Every copy follows rst a clock later.
    // (the captures share one: their reset reaches a few control flip-flops each)
    localparam integer R_RX = 0, R_CMD = 1, R_IN = 2, R_MOTOR = 3, R_SEQ = 3 + LASERS,
                       R_CAP = 4 + LASERS, R_TOP = 5 + LASERS, R_QUEUE = R_TOP + 1,
                       R_TX = R_TOP + 2, RESETS = R_TOP + 3;
    wire [RESETS-1:0] rsts;
    genvar r;
    generate
        for (r = 0; r < RESETS; r = r + 1) begin : reset_tree
            reg_copy copy (.clk(clk), .d(rst), .q(rsts[r]));
        end
    endgenerate
    wire rst_top = rsts[R_TOP];

    // ------------------------------------------------------------ time base
    reg [7:0] us_div_reg = 8'd0;
    reg       us_last_reg = 1'b0;  // the divider's last clock: known a clock ahead
    reg       tick_us_reg = 1'b0;
    always @(posedge clk) begin
        tick_us_reg <= 1'b0;
        us_last_reg <= !rst_top && (us_div_reg == US_DIV[7:0] - 8'd2);
        if (rst_top || us_last_reg) begin
            us_div_reg <= 8'd0;
            tick_us_reg <= ~rst_top;
        end else begin
            us_div_reg <= us_div_reg + 8'd1;
        end
    end

    // ------------------------------------------------------------ configuration (commands)
    wire [7:0]          rx_byte;
    wire                rx_valid;
    wire [7:0]          mode;
    wire [LASERS-1:0]   laser_mask;
    wire [7:0]          glitch_width;
    wire [AGE_W-1:0]    timeout_us;
    wire [LASERS*W-1:0] win_lo;
    wire [LASERS*W-1:0] win_hi;
    wire                status_request;
    wire                cmd_ok;
    wire                cmd_error;
    wire [7:0]          last_seq;

    uart_rx #(.CLK_HZ(CLK_HZ), .BAUD(BAUD)) rx (
        .clk(clk), .rst(rsts[R_RX]), .rxd(rxd), .data(rx_byte), .valid(rx_valid),
        /* verilator lint_off PINCONNECTEMPTY */
        .framing_error()
        /* verilator lint_on PINCONNECTEMPTY */
    );

    cmd_rx #(
        .LASERS(LASERS), .COUNTER_WIDTH(W), .AGE_W(AGE_W), .DEFAULT_MODE(CCPU_MODE_ACQUISITION),
        .DEFAULT_GLITCH(DEFAULT_GLITCH[7:0]), .DEFAULT_TIMEOUT_US(DEFAULT_TIMEOUT_US)
    ) cmd (
        .clk(clk), .rst(rsts[R_CMD]), .rx_data(rx_byte), .rx_valid(rx_valid),
        .mode(mode), .laser_mask(laser_mask), .glitch_width(glitch_width),
        .timeout_us(timeout_us), .win_lo(win_lo), .win_hi(win_hi),
        .status_request(status_request), .cmd_ok(cmd_ok), .cmd_error(cmd_error),
        .last_seq(last_seq)
    );

    // ------------------------------------------------------------ inputs
    // encoders use levels, beam-breaks rises, photodiodes both edges: the rest is unused
    /* verilator lint_off UNUSEDSIGNAL */
    wire [IN_W-1:0] in_level;
    wire [IN_W-1:0] in_rise;
    wire [IN_W-1:0] in_fall;
    /* verilator lint_on UNUSEDSIGNAL */

    // registered: a new width applies a clock later, and the clamp is off the filter's paths
    reg [3:0] filter_width = 4'd0;
    always @(posedge clk) filter_width <= (glitch_width > 8'd15) ? 4'd15 : glitch_width[3:0];

    input_filter #(.WIDTH(IN_W), .FILTER_W(4)) inputs (
        .clk(clk), .rst(rsts[R_IN]), .min_width(filter_width),
        .in_async({photo, beam, enc_b, enc_a}),
        .level(in_level), .rise(in_rise), .fall(in_fall)
    );

    // beam-breaks one clock later, in step with the quadrature decoders' registered outputs;
    // photodiode edges two, in step with the sequencer's registered view of the active motor
    // (the captures take them a clock ahead, pd_*_early, and register them in step)
    reg [PHOTOS-1:0] pd_rise_early = {PHOTOS{1'b0}};
    reg [PHOTOS-1:0] pd_fall_early = {PHOTOS{1'b0}};
    reg [LASERS-1:0] beam_rise = {LASERS{1'b0}};
    always @(posedge clk) begin
        pd_rise_early <= in_rise[3*LASERS +: PHOTOS];
        pd_fall_early <= in_fall[3*LASERS +: PHOTOS];
        beam_rise <= in_rise[2*LASERS +: LASERS];
    end

    // ------------------------------------------------------------ encoders and counters
    wire [LASERS-1:0]   steps;
    wire [LASERS-1:0]   ups;
    wire [LASERS-1:0]   illegal;
    wire [LASERS*W-1:0] counts;
    wire [LASERS*W-1:0] rev_counts;
    wire [LASERS-1:0]   zeroed;
    wire [LASERS-1:0]   rev_valid;
    wire [LASERS-1:0]   stalled;

    genvar g;
    generate
        for (g = 0; g < LASERS; g = g + 1) begin : motor
            quad_decoder #(.X2_XOR(X2_XOR)) dec (
                .clk(clk), .rst(rsts[R_MOTOR + g]), .a(in_level[g]), .b(in_level[LASERS + g]),
                .step(steps[g]), .up(ups[g]), .illegal(illegal[g])
            );
            angle_counter #(.COUNTER_WIDTH(W), .AGE_W(AGE_W)) ctr (
                .clk(clk), .rst(rsts[R_MOTOR + g]), .step(steps[g]), .up(ups[g]),
                .beam_rise(beam_rise[g]),
                .tick_us(tick_us_reg), .timeout_us(timeout_us),
                .count(counts[g*W +: W]), .rev_count(rev_counts[g*W +: W]),
                .zeroed(zeroed[g]), .rev_valid(rev_valid[g]), .stalled(stalled[g])
            );
        end
    endgenerate

    assign motor_ok = zeroed & ~stalled;

    // ------------------------------------------------------------ sequencer
    wire [AI-1:0] active;
    wire          capture_clear;
    wire          capture_accept;
    wire          frame_start;
    wire          frame_done;
    wire [7:0]    cap_flags;
    wire [W-1:0]  start_count;
    wire          capture_busy;
    wire          capture_hit;
    wire          capture_reflection;
    wire [W-1:0]  active_count;
    wire          active_step;
    wire [W-1:0]  active_rev;

    laser_sequencer #(
        .LASERS(LASERS), .COUNTER_WIDTH(W), .COUNTS_PER_REV(COUNTS_PER_REV),
        .DRAIN_STEPS(DRAIN_STEPS)
    ) seq (
        .clk(clk), .rst(rsts[R_SEQ]), .mode(mode), .laser_mask(laser_mask),
        .zeroed(zeroed), .stalled(stalled), .rev_valid(rev_valid), .steps(steps),
        .beam_rise(beam_rise), .illegal(illegal), .counts(counts), .rev_counts(rev_counts),
        .win_lo(win_lo), .win_hi(win_hi),
        .capture_busy(capture_busy), .capture_hit(capture_hit),
        .capture_reflection(capture_reflection),
        .capture_clear(capture_clear), .capture_accept(capture_accept),
        .frame_start(frame_start), .frame_done(frame_done), .flags(cap_flags),
        .start_count(start_count), .laser_en(laser_en), .active(active),
        .active_count(active_count), .active_step(active_step), .active_rev(active_rev)
    );

    // ------------------------------------------------------------ photodiode captures
    reg [TIME_W-1:0] since_step_reg = {TIME_W{1'b0}};
    reg              since_full_reg = 1'b0;  // since_step_reg is all ones: it stays there
    always @(posedge clk) begin
        if (active_step) since_step_reg <= {{(TIME_W-1){1'b0}}, 1'b1};
        else if (!since_full_reg) since_step_reg <= since_step_reg + 1'b1;
        since_full_reg <= !active_step
                          && (since_full_reg || since_step_reg == {{(TIME_W-1){1'b1}}, 1'b0});
    end

    wire [PHOTOS-1:0]   pd_busy;
    wire [PHOTOS-1:0]   pd_hit;
    wire [PHOTOS*3-1:0] pd_pulses;
    wire [PHOTOS-1:0]   pd_reflection;

    // The CAPTURE frame's photodiode fields are read out through one shift chain in frame order
    // (field-major: fall_count of photodiodes 0..3, then width, ...), a nibble per shift:
    // segment e = field * FRAME_PHOTOS + photodiode holds one field of one photodiode and takes
    // the nibble of segment e + 1; the last takes zeros. Photodiodes the frame has no room for
    // are not read; frame slots without one are zero segments.
    localparam integer FRAME_PHOTOS = 4;  // the CAPTURE layout (protocol/ccpu.toml)
    localparam integer FIELDS = 7;
    localparam integer SEGS = FIELDS * FRAME_PHOTOS;
    wire [4*SEGS-1:0] seg_out;
    wire [4*SEGS-1:0] seg_in = {4'd0, seg_out[4*SEGS-1:4]};  // nibble into segment e: 4e +: 4
    // the read-out shift, each capture with its own registered copy (a hundred-odd flip-flops
    // take it in each): reg_copy, in step with shift_reg below
    wire              shift_d;
    reg               shift_reg = 1'b0;  // CAPTURE: this slot takes a nibble off the chain

    genvar k;
    generate
        for (g = 0; g < PHOTOS; g = g + 1) begin : photodiode
            wire [27:0] shift_in;
            wire [27:0] shift_out;
            // the reset and the window's clear in one register by the capture, so neither
            // crosses the chip into its enables; the clear lands a clock late, long before
            // the window accepts edges (the sequencer's switch-on guard)
            reg         cap_reset_reg = 1'b0;
            always @(posedge clk) cap_reset_reg <= rsts[R_CAP] || capture_clear;
            wire        cap_shift;
            reg_copy shift_copy (.clk(clk), .d(shift_d), .q(cap_shift));
            photo_capture #(.COUNTER_WIDTH(W), .TIME_W(TIME_W), .WIDTH_W(WIDTH_W)) cap (
                .clk(clk), .rst(cap_reset_reg), .clear(1'b0),
                .accept(capture_accept),
                .pd_rise_next(pd_rise_early[g]), .pd_fall_next(pd_fall_early[g]),
                .count(active_count),
                .step(active_step), .since_step(since_step_reg),
                .shift(g < FRAME_PHOTOS ? cap_shift : 1'b0), .shift_in(shift_in),
                .shift_out(shift_out),
                .busy(pd_busy[g]), .hit(pd_hit[g]), .pulses(pd_pulses[3*g +: 3]),
                // the parallel results are for the module's own bench; the frame shifts them out
                /* verilator lint_off PINCONNECTEMPTY */
                .rise_count(), .width(), .fall_count(), .rise_dt(), .rise_span(), .fall_dt(),
                .fall_span()
                /* verilator lint_on PINCONNECTEMPTY */
            );
            assign pd_reflection[g] = pd_pulses[3*g +: 3] > 3'd1;
            for (k = 0; k < FIELDS; k = k + 1) begin : field
                if (g < FRAME_PHOTOS) begin : read
                    assign shift_in[4*k +: 4] = seg_in[4*(k*FRAME_PHOTOS + g) +: 4];
                    assign seg_out[4*(k*FRAME_PHOTOS + g) +: 4] = shift_out[4*k +: 4];
                end else begin : unread
                    assign shift_in[4*k +: 4] = 4'd0;
                end
            end
        end
        for (g = PHOTOS; g < FRAME_PHOTOS; g = g + 1) begin : absent_photodiode
            for (k = 0; k < FIELDS; k = k + 1) begin : field
                localparam integer FW = (k == 0) ? W : (k == 1) ? WIDTH_W : (k < 6) ? TIME_W : 4;
                reg [FW-1:0] seg_reg = {FW{1'b0}};
                wire [FW+3:0] shifted = {seg_in[4*(k*FRAME_PHOTOS + g) +: 4], seg_reg};
                always @(posedge clk) begin
                    if (rst_top) seg_reg <= {FW{1'b0}};
                    else if (shift_reg) seg_reg <= shifted[FW+3:4];
                end
                assign seg_out[4*(k*FRAME_PHOTOS + g) +: 4] = seg_reg[3:0];
            end
        end
    endgenerate

    // registered: the sequencer acts on them a clock later, off the critical path
    reg capture_busy_reg = 1'b0;
    reg capture_hit_reg = 1'b0;
    reg capture_reflection_reg = 1'b0;
    always @(posedge clk) begin
        capture_busy_reg <= |pd_busy;
        capture_hit_reg <= |pd_hit;
        capture_reflection_reg <= |pd_reflection;
    end
    assign capture_busy = capture_busy_reg;
    assign capture_hit = capture_hit_reg;
    assign capture_reflection = capture_reflection_reg;

    // ------------------------------------------------------------ status bookkeeping
    localparam integer STATUS_W = $clog2(STATUS_PERIOD_US + 1);
    reg [STATUS_W-1:0] status_timer_reg = {STATUS_W{1'b0}};
    reg                status_due_reg = 1'b1;       // one STATUS right after reset
    reg [LASERS-1:0]   stalled_seen_reg = {LASERS{1'b0}};
    reg [LASERS-1:0]   illegal_sticky_reg = {LASERS{1'b0}};
    reg                dropped_sticky_reg = 1'b0;
    reg                cmd_err_sticky_reg = 1'b0;
    reg [7:0]          cmds_ok_reg = 8'd0;
    reg [7:0]          cmd_errors_reg = 8'd0;
    reg [7:0]          dropped_reg = 8'd0;
    reg [15:0]         status_faults_reg = 16'd0;   // snapshot for the frame being written
    reg                status_poke_reg = 1'b0;      // a command, a request or a stall change
    reg                timer_end_reg = 1'b0;        // the timer is at its last microsecond

    // ------------------------------------------------------------ frame writer
    // STATUS: one byte a clock from a word register. CAPTURE: two clocks a byte (low nibble,
    // then high), the nibbles shifted out of a chain: the header snapshot (laser, flags,
    // rev_count, start_count; loaded while idle) followed by the photodiode segments. A frame
    // slot whose nibble is padding (the high half of the laser byte, of each u16 width and
    // timing field and of each u8 pulse count, the top of a field wider than its register) is
    // zero and does not shift the chain; CAP_DATA marks the slots that do.
    localparam integer HDR_W = 4 + 8 + 2 * W;

    // slot s = 2 * byte + high nibble; byte 0 is the type, the body follows in the order of
    // protocol/ccpu.toml
    function automatic [255:0] cap_data_slots(input integer unused);
        integer s;
        integer q;
        begin
            cap_data_slots = 256'd0;
            for (s = 2; s < 2 * (CAP_BYTES + 1); s = s + 1) begin
                q = s - 2;  // nibble of the body
                if (q < 2) cap_data_slots[s] = (q == 0);                   // laser
                else if (q < 4) cap_data_slots[s] = 1'b1;                  // flags
                else if (q < 52) cap_data_slots[s] = ((q - 4) % 8) < W / 4; // u32 x 6
                else if (q < 68) cap_data_slots[s] = ((q - 52) % 4) < WIDTH_W / 4;  // width
                else if (q < 132) cap_data_slots[s] = ((q - 68) % 4) < TIME_W / 4;  // u16 x 16
                else cap_data_slots[s] = ((q - 132) % 2) == 0;             // pulses, u8 x 4
            end
        end
    endfunction
    localparam [255:0] CAP_DATA = cap_data_slots(0);
    localparam [7:0]   CAP_LAST = 2 * CAP_BYTES[7:0] + 8'd1;  // the high nibble of the last byte
    // CAP_DATA in a block RAM (a ROM), read every clock: the 8-input lookup costs no logic
    // (it took four LUT levels). data_ahead_reg is the RAM's output register, which has no
    // initial value on an iCE40; it is read only in a CAPTURE, long after the first clock.
    (* ram_style = "block" *) reg cap_data_rom [0:255];
    integer ri;
    initial begin
        for (ri = 0; ri < 256; ri = ri + 1) cap_data_rom[ri] = CAP_DATA[ri];
    end
    reg       data_ahead_reg;
    wire [7:0] slot_ahead;
    always @(posedge clk) data_ahead_reg <= cap_data_rom[slot_ahead];

    // The writer's state, one-hot: idle, writing a STATUS, writing a CAPTURE. Leaving idle is
    // decided a clock ahead from registers (go_*_reg), so the choice is off the state's
    // enables; the conditions still hold when it is acted on, because only this writer commits
    // to the queue and a decision waits for the last commit to land.
    reg             w_idle_reg = 1'b1;
    reg             w_stat_reg = 1'b0;
    reg             w_cap_reg = 1'b0;
    reg             go_cap_reg = 1'b0;
    reg             go_drop_reg = 1'b0;
    reg             go_stat_reg = 1'b0;
    reg [6:0]       fidx_reg = 7'd0;
    reg             half_reg = 1'b0;       // CAPTURE: the high nibble of byte fidx_reg
    // CAPTURE: {fidx, half} + 3, the slot whose CAP_DATA bit is read (2 while idle, 3 from
    // the frame's first slot) into data_ahead_reg, a clock later the slot after next
    reg [7:0]       slot_ahead_reg = 8'd2;
    reg             shift_ahead_reg = 1'b0;
    assign slot_ahead = slot_ahead_reg;
    reg [3:0]       lo_reg = 4'd0;
    reg [HDR_W-1:0] hdr_reg = {HDR_W{1'b0}};
    reg             done_reg = 1'b0;
    reg             cap_pending_reg = 1'b0;
    wire            queue_full;

    assign frame_done = done_reg;
    // shift_reg's next value: the slot's CAP_DATA bit in a CAPTURE, else zero (a STATUS starts
    // from idle, where it is zero)
    assign shift_d = w_cap_reg && shift_ahead_reg && !rst_top;

    wire [3:0] laser_nibble = {{(4-AI){1'b0}}, active};  // LASERS <= 16
    wire [3:0] nibble = shift_reg ? hdr_reg[3:0] : 4'd0;
    always @(posedge clk) begin
        if (w_idle_reg)
            hdr_reg <= {start_count, active_rev, cap_flags, laser_nibble};
        else if (shift_reg)
            hdr_reg <= {seg_out[3:0], hdr_reg[HDR_W-1:4]};
    end

    function [31:0] widen(input [W-1:0] v);
        begin
            widen = 32'd0;
            widen[W-1:0] = v;
        end
    endfunction

    // STATUS body, little-endian, in the order of protocol/ccpu.toml (3 lasers): seven 32-bit
    // words. The word for bytes 4k+1..4k+4 is loaded whole into stat_word_reg as byte 4k is
    // written (the type byte, or the last byte of the word before) and shifted out a byte a
    // clock. The load is an AND-OR of the five words that are not constants under a one-hot
    // select that is zero on the clocks that shift, ORed with the shifted word: two LUT levels
    // (a multiplexer between the load and the shift took four).
    wire [7:0]  mask_byte = {{(8-LASERS){1'b0}}, laser_mask};
    wire [31:0] stat_words [0:7];
    generate
        for (g = 0; g < 3; g = g + 1) begin : status_counts
            if (g < LASERS) begin : present
                assign stat_words[1 + g] = widen(rev_counts[g*W +: W]);
            end else begin : absent
                assign stat_words[1 + g] = 32'd0;
            end
        end
    endgenerate
    assign stat_words[0] = {mask_byte, status_faults_reg, mode};
    assign stat_words[4] = CLK_HZ;
    assign stat_words[5] = CCPU_SCHEMA_HASH;
    assign stat_words[6] = {last_seq, dropped_reg, cmd_errors_reg, cmds_ok_reg};
    assign stat_words[7] = 32'd0;

    reg [7:0]  word_sel_reg = 8'd1;    // one-hot: the word the next load takes
    reg [7:0]  load_sel_reg = 8'd1;    // word_sel_reg on a clock that loads, else zero
    reg        shifting_reg = 1'b0;    // a clock that shifts: not the last byte of a word
    reg [31:0] stat_word_reg = 32'd0;
    reg [31:0] picked;
    integer    wi;
    always @(*) begin
        picked = 32'd0;
        for (wi = 0; wi < 8; wi = wi + 1)
            if (load_sel_reg[wi]) picked = picked | stat_words[wi];
    end
    always @(posedge clk) begin
        if (!w_stat_reg) word_sel_reg <= 8'd1;
        else if (fidx_reg[1:0] == 2'd2) word_sel_reg <= {word_sel_reg[6:0], 1'b0};
        // (word_sel_reg does not move on the clock after byte 4k + 3)
        if (!w_stat_reg) load_sel_reg <= 8'd1;
        else load_sel_reg <= (fidx_reg[1:0] == 2'd3) ? word_sel_reg : 8'd0;
        shifting_reg <= w_stat_reg && (fidx_reg[1:0] != 2'd3);
        stat_word_reg <= picked | (shifting_reg ? {8'd0, stat_word_reg[31:8]} : 32'd0);
    end
    // the frame's type byte is next: its first byte (both slots of it in a CAPTURE)
    reg        first_reg = 1'b1;
    always @(posedge clk) first_reg <= w_idle_reg || (first_reg && w_cap_reg && !half_reg);
    wire [7:0] stat_byte = first_reg ? CCPU_STATUS_TYPE : stat_word_reg[7:0];

    wire [7:0] cap_byte = first_reg ? CCPU_CAPTURE_TYPE : {nibble, lo_reg};
    wire [7:0] fbyte = w_cap_reg ? cap_byte : stat_byte;
    // the frame's last slot, registered: known a slot ahead since the slots count up one by one,
    // from compares registered a clock before that (a slot is the one before the last)
    reg        flast_reg = 1'b0;
    reg        cap_last_reg = 1'b0;   // CAPTURE: this slot is CAP_LAST - 1
    reg        stat_last_reg = 1'b0;  // STATUS: this byte is the one before the last
    wire       flast = flast_reg;
    always @(posedge clk) begin
        cap_last_reg <= (slot_ahead_reg == CAP_LAST + 8'd1);
        stat_last_reg <= (fidx_reg == STAT_BYTES[6:0] - 7'd2);
        flast_reg <= !rst_top && ((w_cap_reg && cap_last_reg) || (w_stat_reg && stat_last_reg));
    end

    // the queue's write port, registered to keep the byte multiplexer off the RAM's path
    reg [6:0] wr_addr_q = 7'd0;
    reg [7:0] wr_data_q = 8'd0;
    reg       wr_en_q = 1'b0;
    reg       wr_commit_q = 1'b0;
    reg [6:0] wr_len_q = 7'd0;
    always @(posedge clk) begin
        wr_addr_q <= fidx_reg;
        wr_data_q <= fbyte;
        wr_en_q <= w_stat_reg || (w_cap_reg && half_reg);
        wr_commit_q <= flast;
        wr_len_q <= w_cap_reg ? CAP_BYTES[6:0] + 7'd1 : STAT_BYTES[6:0] + 7'd1;
    end
    // the decisions' common terms, kept as nets so each decision is two LUT levels (left to
    // itself, synthesis chains them through LUTs it shares with the status bookkeeping)
    (* keep *) wire writer_free = w_idle_reg && !wr_commit_q && !go_stat_reg && !rst_top;
    (* keep *) wire cap_ready = cap_pending_reg && !go_cap_reg && !go_drop_reg;
    (* keep *) wire stat_ready = status_due_reg && !cap_pending_reg && !go_cap_reg && !go_drop_reg;

    // status bookkeeping: what the next STATUS reports, snapshotted as it is decided
    always @(posedge clk) begin
        illegal_sticky_reg <= illegal_sticky_reg | illegal;
        if (cmd_ok) cmds_ok_reg <= cmds_ok_reg + 8'd1;
        if (cmd_error) begin
            cmd_errors_reg <= cmd_errors_reg + 8'd1;
            cmd_err_sticky_reg <= 1'b1;
        end
        stalled_seen_reg <= stalled;
        // both registered, so a STATUS is due a clock after its cause (the timer moves once a
        // microsecond, so its end is known long before the tick)
        timer_end_reg <= (status_timer_reg == STATUS_PERIOD_US[STATUS_W-1:0] - 1'b1);
        status_poke_reg <= cmd_ok || status_request || stalled != stalled_seen_reg;
        if (tick_us_reg) begin
            if (timer_end_reg) begin
                status_timer_reg <= {STATUS_W{1'b0}};
                status_due_reg <= 1'b1;
            end else begin
                status_timer_reg <= status_timer_reg + 1'b1;
            end
        end
        if (status_poke_reg) status_due_reg <= 1'b1;
        if (go_drop_reg) begin
            dropped_reg <= dropped_reg + 8'd1;
            dropped_sticky_reg <= 1'b1;
        end
        if (go_stat_reg) begin
            status_due_reg <= 1'b0;
            status_faults_reg <= 16'd0;
            status_faults_reg[LASERS-1:0] <= stalled;
            status_faults_reg[LASERS +: LASERS] <= illegal_sticky_reg | illegal;
            status_faults_reg[CCPU_FAULT_BIT_FRAME_DROPPED[3:0]] <= dropped_sticky_reg;
            status_faults_reg[CCPU_FAULT_BIT_COMMAND_ERROR[3:0]] <= cmd_err_sticky_reg;
            illegal_sticky_reg <= {LASERS{1'b0}};
            dropped_sticky_reg <= 1'b0;
            cmd_err_sticky_reg <= 1'b0;
        end
        if (rst_top) begin
            status_due_reg <= 1'b1;
            status_timer_reg <= {STATUS_W{1'b0}};
            stalled_seen_reg <= {LASERS{1'b0}};
            illegal_sticky_reg <= {LASERS{1'b0}};
            dropped_sticky_reg <= 1'b0;
            cmd_err_sticky_reg <= 1'b0;
            cmds_ok_reg <= 8'd0;
            cmd_errors_reg <= 8'd0;
            dropped_reg <= 8'd0;
        end
    end

    // decisions, a clock ahead; a capture goes first (the commit of the frame before must
    // have landed: `full` is decided on it)
    always @(posedge clk) begin
        go_cap_reg <= writer_free && cap_ready && !queue_full;
        go_drop_reg <= writer_free && cap_ready && queue_full;
        go_stat_reg <= writer_free && stat_ready && !queue_full;
        done_reg <= go_drop_reg || (w_cap_reg && flast);
        if (frame_start) cap_pending_reg <= 1'b1;
        if (go_drop_reg || go_cap_reg) cap_pending_reg <= 1'b0;
        if (rst_top) cap_pending_reg <= 1'b0;
    end

    // the writer's state
    always @(posedge clk) begin
        w_idle_reg <= (w_idle_reg && !go_cap_reg && !go_stat_reg) || (w_cap_reg && flast)
                      || (w_stat_reg && flast) || rst_top;
        w_stat_reg <= (go_stat_reg || (w_stat_reg && !flast)) && !rst_top;
        w_cap_reg <= (go_cap_reg || (w_cap_reg && !flast)) && !rst_top;
    end

    // the slot counters and the chain's shift, by state
    always @(posedge clk) begin
        if (w_idle_reg) begin
            fidx_reg <= 7'd0;
            half_reg <= 1'b0;
            slot_ahead_reg <= go_cap_reg ? 8'd3 : 8'd2;
            shift_ahead_reg <= CAP_DATA[1];
        end
        if (w_cap_reg) begin
            half_reg <= ~half_reg;
            if (half_reg) fidx_reg <= fidx_reg + 7'd1;
            else lo_reg <= nibble;
            slot_ahead_reg <= slot_ahead_reg + 8'd1;
            shift_ahead_reg <= data_ahead_reg;
        end
        if (w_stat_reg) fidx_reg <= fidx_reg + 7'd1;
        shift_reg <= shift_d;
    end

    // ------------------------------------------------------------ frames out
    wire [7:0] q_data;
    wire       q_valid;
    wire       q_last;
    wire       q_ready;
    wire [7:0] s_data;
    wire       s_valid;
    wire       s_ready;

    frame_queue #(.SLOTS(4)) queue (
        .clk(clk), .rst(rsts[R_QUEUE]),
        .wr_addr(wr_addr_q), .wr_data(wr_data_q), .wr_en(wr_en_q), .wr_commit(wr_commit_q),
        .wr_len(wr_len_q), .full(queue_full),
        .out_data(q_data), .out_valid(q_valid), .out_last(q_last), .out_ready(q_ready)
    );

    slip_tx framer (
        .clk(clk), .rst(rsts[R_TX]),
        .in_data(q_data), .in_valid(q_valid), .in_last(q_last), .in_ready(q_ready),
        .out_data(s_data), .out_valid(s_valid), .out_ready(s_ready)
    );

    uart_tx #(.CLK_HZ(CLK_HZ), .BAUD(BAUD)) tx (
        .clk(clk), .rst(rsts[R_TX]), .in_data(s_data), .in_valid(s_valid), .in_ready(s_ready),
        .txd(txd),
        /* verilator lint_off PINCONNECTEMPTY */
        .busy()
        /* verilator lint_on PINCONNECTEMPTY */
    );

endmodule

`default_nettype wire
