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
    // a pulse still open when its window closes is waited for this many steps at most (a
    // sixteenth of a revolution: every beam's pulse is far shorter, a stuck photodiode is not)
    parameter integer DRAIN_STEPS = COUNTS_PER_REV / 16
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

    // ------------------------------------------------------------ reset
    // The reset, registered once per block that uses it (reg_copy): each copy drives one
    // block, so no single net carries it across the chip (the iCE40's global buffers are taken
    // by the clock and the widest enables). Every copy follows rst a clock later.
    // (the captures share one: their reset reaches a few control flip-flops each)
    localparam integer R_RX = 0, R_CMD = 1, R_IN = 2, R_MOTOR = 3, R_SEQ = 3 + LASERS,
                       R_CAP = 4 + LASERS, R_TOP = 5 + LASERS, R_QUEUE = R_TOP + 1,
                       R_TX = R_TOP + 2, R_STATUS = R_TOP + 3, R_WRITER = R_TOP + 4,
                       RESETS = R_TOP + 5;
    wire [RESETS-1:0] rsts;
    genvar r;
    generate
        for (r = 0; r < RESETS; r = r + 1) begin : reset_tree
            reg_copy copy (.clk(clk), .d(rst), .q(rsts[r]));
        end
    endgenerate
    wire rst_top = rsts[R_TOP];

    // ------------------------------------------------------------ time base
    wire tick_us;
    us_tick #(.CLK_HZ(CLK_HZ)) time_base (.clk(clk), .rst(rst_top), .tick(tick_us));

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

    wire [7:0]          cmd_byte;
    wire                cmd_byte_valid;
    wire                cmd_end;
    wire                cmd_bad_escape;
    wire                cmd_aborted;

    uart_rx #(.CLK_HZ(CLK_HZ), .BAUD(BAUD)) rx (
        .clk(clk), .rst(rsts[R_RX]), .rxd(rxd), .data(rx_byte), .valid(rx_valid),
        /* verilator lint_off PINCONNECTEMPTY */
        .framing_error()
        /* verilator lint_on PINCONNECTEMPTY */
    );

    slip_rx unframer (
        .clk(clk), .rst(rsts[R_RX]), .rx_data(rx_byte), .rx_valid(rx_valid),
        .data(cmd_byte), .data_valid(cmd_byte_valid), .frame_end(cmd_end),
        .bad_escape(cmd_bad_escape), .aborted(cmd_aborted)
    );

    cmd_decoder #(
        .LASERS(LASERS), .COUNTER_WIDTH(W), .AGE_W(AGE_W), .DEFAULT_MODE(CCPU_MODE_ACQUISITION),
        .DEFAULT_GLITCH(DEFAULT_GLITCH[7:0]), .DEFAULT_TIMEOUT_US(DEFAULT_TIMEOUT_US)
    ) cmd (
        .clk(clk), .rst(rsts[R_CMD]), .in_data(cmd_byte), .in_data_valid(cmd_byte_valid),
        .in_frame_end(cmd_end), .in_bad_escape(cmd_bad_escape), .in_aborted(cmd_aborted),
        .mode(mode), .laser_mask(laser_mask), .glitch_width(glitch_width),
        .timeout_us(timeout_us), .win_lo(win_lo), .win_hi(win_hi),
        .status_request(status_request), .cmd_ok(cmd_ok), .cmd_error(cmd_error),
        .last_seq(last_seq)
    );

    // ------------------------------------------------------------ inputs
    // encoders use levels, beam-breaks rises, photodiodes both edges and levels (STATUS's
    // PHOTO_STUCK): the rest is unused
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
                .tick_us(tick_us), .timeout_us(timeout_us),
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
    wire [TIME_W-1:0] since_step;
    step_timer #(.TIME_W(TIME_W)) step_time (.clk(clk), .step(active_step), .since_step(since_step));

    wire [PHOTOS-1:0]   pd_busy;
    wire [PHOTOS-1:0]   pd_hit;
    wire [PHOTOS*3-1:0] pd_pulses;
    wire [PHOTOS-1:0]   pd_reflection;

    // The CAPTURE frame's photodiode fields are read out through one shift chain in frame order
    // (field-major: all photodiodes' first field, then the next, in the order of
    // protocol/ccpu.toml), a nibble per shift: segment e = rank * FRAME_PHOTOS + photodiode
    // holds one field of one photodiode (rank: the field's place in the frame among the seven)
    // and takes the nibble of segment e + 1; the last takes zeros. Photodiodes the frame has no
    // room for are not read; frame slots without one are zero segments.
    localparam integer FRAME_PHOTOS = CCPU_CAPTURE_FALL_COUNT_COUNT;
    localparam integer FIELDS = 7;  // photo_capture's shift fields, k = 0..6
    localparam integer SEGS = FIELDS * FRAME_PHOTOS;
    function automatic integer field_offset(input integer k);  // photo_capture's field order
        begin
            case (k)
                0: field_offset = CCPU_CAPTURE_FALL_COUNT_OFFSET;
                1: field_offset = CCPU_CAPTURE_WIDTH_OFFSET;
                2: field_offset = CCPU_CAPTURE_RISE_DT_OFFSET;
                3: field_offset = CCPU_CAPTURE_RISE_SPAN_OFFSET;
                4: field_offset = CCPU_CAPTURE_FALL_DT_OFFSET;
                5: field_offset = CCPU_CAPTURE_FALL_SPAN_OFFSET;
                default: field_offset = CCPU_CAPTURE_PULSES_OFFSET;
            endcase
        end
    endfunction
    function automatic integer rank(input integer k);
        integer j;
        begin
            rank = 0;
            for (j = 0; j < FIELDS; j = j + 1)
                if (field_offset(j) < field_offset(k)) rank = rank + 1;
        end
    endfunction
    wire [4*SEGS-1:0] seg_out;
    wire [4*SEGS-1:0] seg_in = {4'd0, seg_out[4*SEGS-1:4]};  // nibble into segment e: 4e +: 4
    // the read-out shift, each capture with its own registered copy (a hundred-odd flip-flops
    // take it in each): reg_copy, in step with the writer's chain_shift
    wire              shift_d;
    /* verilator lint_off UNUSEDSIGNAL */
    wire              shift;  // the absent photodiodes' zero segments (PHOTOS < 4) shift on it
    /* verilator lint_on UNUSEDSIGNAL */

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
                .step(active_step), .since_step(since_step),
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
                    assign shift_in[4*k +: 4] = seg_in[4*(rank(k)*FRAME_PHOTOS + g) +: 4];
                    assign seg_out[4*(rank(k)*FRAME_PHOTOS + g) +: 4] = shift_out[4*k +: 4];
                end else begin : unread
                    assign shift_in[4*k +: 4] = 4'd0;
                end
            end
        end
        for (g = PHOTOS; g < FRAME_PHOTOS; g = g + 1) begin : absent_photodiode
            for (k = 0; k < FIELDS; k = k + 1) begin : field
                localparam integer FW = (k == 0) ? W : (k == 1) ? WIDTH_W : (k < 6) ? TIME_W : 4;
                reg [FW-1:0] seg_reg = {FW{1'b0}};
                wire [FW+3:0] shifted = {seg_in[4*(rank(k)*FRAME_PHOTOS + g) +: 4], seg_reg};
                always @(posedge clk) begin
                    if (rst_top) seg_reg <= {FW{1'b0}};
                    else if (shift) seg_reg <= shifted[FW+3:4];
                end
                assign seg_out[4*(rank(k)*FRAME_PHOTOS + g) +: 4] = seg_reg[3:0];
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

    // ------------------------------------------------------------ status and frames
    wire        status_due;
    wire        status_take;
    wire        capture_drop;
    wire [15:0] status_faults;
    wire [7:0]  cmds_ok;
    wire [7:0]  cmd_errors;
    wire [7:0]  frames_dropped;
    wire        queue_full;
    wire [6:0]  wr_addr;
    wire [7:0]  wr_data;
    wire        wr_en;
    wire        wr_commit;
    wire [6:0]  wr_len;

    status_regs #(.LASERS(LASERS), .PHOTOS(PHOTOS), .STATUS_PERIOD_US(STATUS_PERIOD_US)) status (
        .clk(clk), .rst(rsts[R_STATUS]), .tick_us(tick_us), .stalled(stalled),
        .illegal(illegal), .cmd_ok(cmd_ok), .cmd_error(cmd_error),
        .status_request(status_request), .take(status_take), .dropped(capture_drop),
        .window_end(frame_start), .photo_lit(in_level[3*LASERS +: PHOTOS]),
        .due(status_due), .faults(status_faults), .cmds_ok(cmds_ok), .cmd_errors(cmd_errors),
        .frames_dropped(frames_dropped)
    );

    frame_writer #(
        .LASERS(LASERS), .COUNTER_WIDTH(W), .WIDTH_W(WIDTH_W), .TIME_W(TIME_W), .CLK_HZ(CLK_HZ)
    ) writer (
        .clk(clk), .rst(rsts[R_WRITER]),
        .frame_start(frame_start), .status_due(status_due), .queue_full(queue_full),
        .status_take(status_take), .capture_drop(capture_drop), .frame_done(frame_done),
        .laser(active), .flags(cap_flags), .rev_count(active_rev), .start_count(start_count),
        .chain_in(seg_out[3:0]), .chain_shift_next(shift_d), .chain_shift(shift),
        .mode(mode), .laser_mask(laser_mask), .faults(status_faults), .rev_counts(rev_counts),
        .cmds_ok(cmds_ok), .cmd_errors(cmd_errors), .frames_dropped(frames_dropped),
        .last_seq(last_seq),
        .wr_addr(wr_addr), .wr_data(wr_data), .wr_en(wr_en), .wr_commit(wr_commit),
        .wr_len(wr_len)
    );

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
        .wr_addr(wr_addr), .wr_data(wr_data), .wr_en(wr_en), .wr_commit(wr_commit),
        .wr_len(wr_len), .full(queue_full),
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
