`timescale 1ns / 1ps
`default_nettype none

// Frame writer: writes each CAPTURE and STATUS frame's bytes into frame_queue, a CAPTURE as
// soon as the sequencer closes a window (or dropped, counted, when the queue is full), a STATUS
// when status_regs says one is due and no CAPTURE waits.
//
// STATUS: one byte a clock from a word register. CAPTURE: two clocks a byte (low nibble, then
// high), the nibbles shifted out of a chain: the header snapshot (laser, flags, rev_count,
// start_count; loaded while idle) followed by the photodiode segments (chain_in; chain_shift
// moves them). A frame slot whose nibble is padding (the high half of the laser byte, of each
// u16 width and timing field and of each u8 pulse count, the top of a field wider than its
// register) is zero and does not shift the chain; CAP_DATA marks the slots that do.
module frame_writer #(
    parameter integer LASERS = 3,
    parameter integer COUNTER_WIDTH = 32,
    parameter integer WIDTH_W = 8,   // photo_capture's pulse width register
    parameter integer TIME_W = 12,   // photo_capture's dt/span registers
    parameter integer CLK_HZ = 48_000_000
) (
    input  wire                            clk,
    input  wire                            rst,

    // what to write, and when
    input  wire                            frame_start,   // strobe: a CAPTURE is ready
    input  wire                            status_due,
    input  wire                            queue_full,
    output wire                            status_take,   // strobe: a STATUS starts
    output wire                            capture_drop,  // strobe: a CAPTURE is dropped
    output wire                            frame_done,    // strobe: a CAPTURE written or dropped

    // CAPTURE: the header, held from frame_start until the frame starts, and the chain
    input  wire [$clog2(LASERS)-1:0]       laser,
    input  wire [7:0]                      flags,
    input  wire [COUNTER_WIDTH-1:0]        rev_count,
    input  wire [COUNTER_WIDTH-1:0]        start_count,
    input  wire [3:0]                      chain_in,
    output wire                            chain_shift_next,  // chain_shift a clock ahead
    output wire                            chain_shift,

    // STATUS: the fields, read as the frame is written
    input  wire [7:0]                      mode,
    input  wire [LASERS-1:0]               laser_mask,
    input  wire [15:0]                     faults,
    input  wire [LASERS*COUNTER_WIDTH-1:0] rev_counts,
    input  wire [7:0]                      cmds_ok,
    input  wire [7:0]                      cmd_errors,
    input  wire [7:0]                      frames_dropped,
    input  wire [7:0]                      last_seq,

    // frame_queue's write port
    output wire [6:0]                      wr_addr,
    output wire [7:0]                      wr_data,
    output wire                            wr_en,
    output wire                            wr_commit,
    output wire [6:0]                      wr_len
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    localparam integer W = COUNTER_WIDTH;
    localparam integer AI = $clog2(LASERS);
    localparam integer CAP_BYTES = CCPU_CAPTURE_LEN;
    localparam integer STAT_BYTES = CCPU_STATUS_LEN;

    // ------------------------------------------------------------ state
    // One-hot. Leaving idle is decided a clock ahead from registers (go_*_reg), so the choice
    // is off the state's enables; the conditions still hold when it is acted on, because only
    // this writer commits to the queue and a decision waits for the last commit to land.
    localparam integer S_IDLE = 0, S_STATUS = 1, S_CAPTURE = 2;
    localparam [2:0] IDLE = 3'b001 << S_IDLE, STATUS = 3'b001 << S_STATUS,
                     CAPTURE = 3'b001 << S_CAPTURE;
    reg  [2:0] state_reg = IDLE;
    reg  [2:0] state_next;
    wire       idle = state_reg[S_IDLE];
    wire       in_status = state_reg[S_STATUS];
    wire       in_capture = state_reg[S_CAPTURE];

    reg        go_cap_reg = 1'b0;
    reg        go_drop_reg = 1'b0;
    reg        go_stat_reg = 1'b0;
    reg        flast_reg = 1'b0;  // this slot is the frame's last

    always @(*) begin
        state_next = state_reg;
        case (1'b1)  // one-hot
            state_reg[S_IDLE]:
                if (go_cap_reg) state_next = CAPTURE;
                else if (go_stat_reg) state_next = STATUS;
            state_reg[S_STATUS], state_reg[S_CAPTURE]:
                if (flast_reg) state_next = IDLE;
            default: state_next = IDLE;
        endcase
        if (rst) state_next = IDLE;
    end

    always @(posedge clk) state_reg <= state_next;

    // ------------------------------------------------------------ slots
    // The layout is protocol/ccpu.toml's (ccpu_protocol.vh). The header fields come before the
    // photodiode fields, in any order among themselves; each field's register holds the low
    // `bits` of each element, the rest of the element is padding.
    localparam integer LASER_BITS = 4;  // laser_nibble
    localparam integer FLAGS_BITS = 8;
    localparam integer PULSES_BITS = 4; // photo_capture's pulse count field

    // slot s = 2 * byte + high nibble; byte 0 is the type, the body follows
    function automatic field_data(input integer q, input integer ofs, input integer size,
                                  input integer count, input integer bits);
        begin
            field_data = q >= 2 * ofs && q < 2 * (ofs + size * count)
                         && ((q - 2 * ofs) % (2 * size)) < bits / 4;
        end
    endfunction
    function automatic [255:0] cap_data_slots(input integer unused);
        integer s;
        integer q;
        begin
            cap_data_slots = 256'd0;
            for (s = 2; s < 2 * (CAP_BYTES + 1); s = s + 1) begin
                q = s - 2;  // nibble of the body
                cap_data_slots[s] =
                    field_data(q, CCPU_CAPTURE_LASER_OFFSET, CCPU_CAPTURE_LASER_SIZE,
                               CCPU_CAPTURE_LASER_COUNT, LASER_BITS)
                    | field_data(q, CCPU_CAPTURE_FLAGS_OFFSET, CCPU_CAPTURE_FLAGS_SIZE,
                                 CCPU_CAPTURE_FLAGS_COUNT, FLAGS_BITS)
                    | field_data(q, CCPU_CAPTURE_REV_COUNT_OFFSET, CCPU_CAPTURE_REV_COUNT_SIZE,
                                 CCPU_CAPTURE_REV_COUNT_COUNT, W)
                    | field_data(q, CCPU_CAPTURE_START_COUNT_OFFSET,
                                 CCPU_CAPTURE_START_COUNT_SIZE, CCPU_CAPTURE_START_COUNT_COUNT, W)
                    | field_data(q, CCPU_CAPTURE_FALL_COUNT_OFFSET, CCPU_CAPTURE_FALL_COUNT_SIZE,
                                 CCPU_CAPTURE_FALL_COUNT_COUNT, W)
                    | field_data(q, CCPU_CAPTURE_WIDTH_OFFSET, CCPU_CAPTURE_WIDTH_SIZE,
                                 CCPU_CAPTURE_WIDTH_COUNT, WIDTH_W)
                    | field_data(q, CCPU_CAPTURE_RISE_DT_OFFSET, CCPU_CAPTURE_RISE_DT_SIZE,
                                 CCPU_CAPTURE_RISE_DT_COUNT, TIME_W)
                    | field_data(q, CCPU_CAPTURE_RISE_SPAN_OFFSET, CCPU_CAPTURE_RISE_SPAN_SIZE,
                                 CCPU_CAPTURE_RISE_SPAN_COUNT, TIME_W)
                    | field_data(q, CCPU_CAPTURE_FALL_DT_OFFSET, CCPU_CAPTURE_FALL_DT_SIZE,
                                 CCPU_CAPTURE_FALL_DT_COUNT, TIME_W)
                    | field_data(q, CCPU_CAPTURE_FALL_SPAN_OFFSET, CCPU_CAPTURE_FALL_SPAN_SIZE,
                                 CCPU_CAPTURE_FALL_SPAN_COUNT, TIME_W)
                    | field_data(q, CCPU_CAPTURE_PULSES_OFFSET, CCPU_CAPTURE_PULSES_SIZE,
                                 CCPU_CAPTURE_PULSES_COUNT, PULSES_BITS);
            end
        end
    endfunction
    localparam [255:0] CAP_DATA = cap_data_slots(0);

    // the header snapshot: its fields' data nibbles in frame order
    localparam integer HDR_W = LASER_BITS + FLAGS_BITS + 2 * W;
    function automatic integer hdr_pos(input integer ofs);  // data nibbles before offset ofs
        begin
            hdr_pos = (CCPU_CAPTURE_LASER_OFFSET < ofs ? LASER_BITS / 4 : 0)
                      + (CCPU_CAPTURE_FLAGS_OFFSET < ofs ? FLAGS_BITS / 4 : 0)
                      + (CCPU_CAPTURE_REV_COUNT_OFFSET < ofs ? W / 4 : 0)
                      + (CCPU_CAPTURE_START_COUNT_OFFSET < ofs ? W / 4 : 0);
        end
    endfunction
    localparam integer POS_LASER = hdr_pos(CCPU_CAPTURE_LASER_OFFSET);
    localparam integer POS_FLAGS = hdr_pos(CCPU_CAPTURE_FLAGS_OFFSET);
    localparam integer POS_REV_COUNT = hdr_pos(CCPU_CAPTURE_REV_COUNT_OFFSET);
    localparam integer POS_START_COUNT = hdr_pos(CCPU_CAPTURE_START_COUNT_OFFSET);
    // the chain behind the header starts at the photodiode fields: they must all come later
    function automatic header_first(input integer unused);
        integer hdr_end;
        begin
            hdr_end = CCPU_CAPTURE_LASER_OFFSET;
            if (CCPU_CAPTURE_FLAGS_OFFSET > hdr_end) hdr_end = CCPU_CAPTURE_FLAGS_OFFSET;
            if (CCPU_CAPTURE_REV_COUNT_OFFSET > hdr_end) hdr_end = CCPU_CAPTURE_REV_COUNT_OFFSET;
            if (CCPU_CAPTURE_START_COUNT_OFFSET > hdr_end)
                hdr_end = CCPU_CAPTURE_START_COUNT_OFFSET;
            header_first = hdr_end < CCPU_CAPTURE_FALL_COUNT_OFFSET
                           && hdr_end < CCPU_CAPTURE_WIDTH_OFFSET
                           && hdr_end < CCPU_CAPTURE_RISE_DT_OFFSET
                           && hdr_end < CCPU_CAPTURE_RISE_SPAN_OFFSET
                           && hdr_end < CCPU_CAPTURE_FALL_DT_OFFSET
                           && hdr_end < CCPU_CAPTURE_FALL_SPAN_OFFSET
                           && hdr_end < CCPU_CAPTURE_PULSES_OFFSET;
        end
    endfunction
    generate
        if (!header_first(0)) begin : layout_check
            // elaboration stops here: no such module
            capture_header_fields_must_precede_the_photodiode_fields stop ();
        end
    endgenerate
    localparam [7:0]   CAP_LAST = 2 * CAP_BYTES[7:0] + 8'd1;  // the high nibble of the last byte
    // CAP_DATA in a block RAM (a ROM), read every clock: the 8-input lookup costs no logic.
    // data_ahead_reg is the RAM's output register, which has no initial value on an iCE40; it
    // is read only in a CAPTURE, long after the first clock.
    (* ram_style = "block" *) reg cap_data_rom [0:255];
    integer ri;
    initial begin
        for (ri = 0; ri < 256; ri = ri + 1) cap_data_rom[ri] = CAP_DATA[ri];
    end
    reg        data_ahead_reg;
    // CAPTURE: {fidx, half} + 3, the slot whose CAP_DATA bit is read (2 while idle, 3 from
    // the frame's first slot) into data_ahead_reg, a clock later the slot after next
    reg [7:0]  slot_ahead_reg = 8'd2;
    always @(posedge clk) data_ahead_reg <= cap_data_rom[slot_ahead_reg];

    reg [6:0]       fidx_reg = 7'd0;
    reg             half_reg = 1'b0;   // CAPTURE: the high nibble of byte fidx_reg
    reg             shift_ahead_reg = 1'b0;
    reg             shift_reg = 1'b0;  // CAPTURE: this slot takes a nibble off the chain
    reg [3:0]       lo_reg = 4'd0;
    reg [HDR_W-1:0] hdr_reg = {HDR_W{1'b0}};
    reg             done_reg = 1'b0;
    reg             cap_pending_reg = 1'b0;

    assign frame_done = done_reg;
    assign status_take = go_stat_reg;
    assign capture_drop = go_drop_reg;
    assign chain_shift = shift_reg;
    // shift_reg's next value: the slot's CAP_DATA bit in a CAPTURE, else zero (a STATUS starts
    // from idle, where it is zero)
    assign chain_shift_next = in_capture && shift_ahead_reg && !rst;

    wire [3:0] laser_nibble = {{(4-AI){1'b0}}, laser};  // LASERS <= 16
    wire [HDR_W-1:0] hdr_load;
    assign hdr_load[4*POS_LASER +: LASER_BITS] = laser_nibble;
    assign hdr_load[4*POS_FLAGS +: FLAGS_BITS] = flags;
    assign hdr_load[4*POS_REV_COUNT +: W] = rev_count;
    assign hdr_load[4*POS_START_COUNT +: W] = start_count;
    wire [3:0] nibble = shift_reg ? hdr_reg[3:0] : 4'd0;
    always @(posedge clk) begin
        if (idle)
            hdr_reg <= hdr_load;
        else if (shift_reg)
            hdr_reg <= {chain_in, hdr_reg[HDR_W-1:4]};
    end

    // ------------------------------------------------------------ STATUS bytes
    // The body, little-endian, laid out by protocol/ccpu.toml, read out as 32-bit words (up to
    // eight). The word for bytes 4k+1..4k+4 is loaded whole into stat_word_reg as byte 4k is
    // written (the type byte, or the last byte of the word before) and shifted out a byte a
    // clock. The load is an AND-OR of the words that are not constants under a one-hot select
    // that is zero on the clocks that shift, ORed with the shifted word: two LUT levels.
    localparam integer BODY_W = 256;
    // value, cut to its field's bytes, at the field's offset
    function automatic [BODY_W-1:0] at(input integer ofs, input integer bytes,
                                       input [BODY_W-1:0] value);
        begin
            at = (value & ~({BODY_W{1'b1}} << (8 * bytes))) << (8 * ofs);
        end
    endfunction
    localparam integer REV_W = 8 * CCPU_STATUS_REV_COUNTS_SIZE;
    function [REV_W-1:0] widen(input [W-1:0] v);
        begin
            widen = {REV_W{1'b0}};
            widen[W-1:0] = v;
        end
    endfunction
    wire [CCPU_STATUS_REV_COUNTS_COUNT*REV_W-1:0] rev_field;
    genvar g;
    generate
        for (g = 0; g < CCPU_STATUS_REV_COUNTS_COUNT; g = g + 1) begin : status_counts
            if (g < LASERS) begin : present
                assign rev_field[g*REV_W +: REV_W] = widen(rev_counts[g*W +: W]);
            end else begin : absent
                assign rev_field[g*REV_W +: REV_W] = {REV_W{1'b0}};
            end
        end
    endgenerate
    // each field zero-extended into the body
    /* verilator lint_off WIDTH */
    wire [BODY_W-1:0] stat_body =
          at(CCPU_STATUS_MODE_OFFSET,
             CCPU_STATUS_MODE_SIZE * CCPU_STATUS_MODE_COUNT, mode)
        | at(CCPU_STATUS_FAULTS_OFFSET,
             CCPU_STATUS_FAULTS_SIZE * CCPU_STATUS_FAULTS_COUNT, faults)
        | at(CCPU_STATUS_LASER_MASK_OFFSET,
             CCPU_STATUS_LASER_MASK_SIZE * CCPU_STATUS_LASER_MASK_COUNT, laser_mask)
        | at(CCPU_STATUS_REV_COUNTS_OFFSET,
             CCPU_STATUS_REV_COUNTS_SIZE * CCPU_STATUS_REV_COUNTS_COUNT, rev_field)
        | at(CCPU_STATUS_CLK_HZ_OFFSET,
             CCPU_STATUS_CLK_HZ_SIZE * CCPU_STATUS_CLK_HZ_COUNT, CLK_HZ)
        | at(CCPU_STATUS_SCHEMA_HASH_OFFSET,
             CCPU_STATUS_SCHEMA_HASH_SIZE * CCPU_STATUS_SCHEMA_HASH_COUNT, CCPU_SCHEMA_HASH)
        | at(CCPU_STATUS_COMMANDS_OK_OFFSET,
             CCPU_STATUS_COMMANDS_OK_SIZE * CCPU_STATUS_COMMANDS_OK_COUNT, cmds_ok)
        | at(CCPU_STATUS_COMMAND_ERRORS_OFFSET,
             CCPU_STATUS_COMMAND_ERRORS_SIZE * CCPU_STATUS_COMMAND_ERRORS_COUNT, cmd_errors)
        | at(CCPU_STATUS_FRAMES_DROPPED_OFFSET,
             CCPU_STATUS_FRAMES_DROPPED_SIZE * CCPU_STATUS_FRAMES_DROPPED_COUNT, frames_dropped)
        | at(CCPU_STATUS_LAST_COMMAND_SEQ_OFFSET,
             CCPU_STATUS_LAST_COMMAND_SEQ_SIZE * CCPU_STATUS_LAST_COMMAND_SEQ_COUNT, last_seq);
    /* verilator lint_on WIDTH */
    wire [31:0] stat_words [0:7];
    generate
        for (g = 0; g < 8; g = g + 1) begin : status_words
            assign stat_words[g] = stat_body[32*g +: 32];
        end
    endgenerate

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
        if (!in_status) word_sel_reg <= 8'd1;
        else if (fidx_reg[1:0] == 2'd2) word_sel_reg <= {word_sel_reg[6:0], 1'b0};
        // (word_sel_reg does not move on the clock after byte 4k + 3)
        if (!in_status) load_sel_reg <= 8'd1;
        else load_sel_reg <= (fidx_reg[1:0] == 2'd3) ? word_sel_reg : 8'd0;
        shifting_reg <= in_status && (fidx_reg[1:0] != 2'd3);
        stat_word_reg <= picked | (shifting_reg ? {8'd0, stat_word_reg[31:8]} : 32'd0);
    end

    // ------------------------------------------------------------ the byte out
    // the frame's type byte is next: its first byte (both slots of it in a CAPTURE)
    reg        first_reg = 1'b1;
    always @(posedge clk) first_reg <= idle || (first_reg && in_capture && !half_reg);
    wire [7:0] stat_byte = first_reg ? CCPU_STATUS_TYPE : stat_word_reg[7:0];
    wire [7:0] cap_byte = first_reg ? CCPU_CAPTURE_TYPE : {nibble, lo_reg};
    wire [7:0] fbyte = in_capture ? cap_byte : stat_byte;

    // the frame's last slot, registered: known a slot ahead since the slots count up one by one,
    // from compares registered a clock before that (a slot is the one before the last)
    reg        cap_last_reg = 1'b0;   // CAPTURE: this slot is CAP_LAST - 1
    reg        stat_last_reg = 1'b0;  // STATUS: this byte is the one before the last
    always @(posedge clk) begin
        cap_last_reg <= (slot_ahead_reg == CAP_LAST + 8'd1);
        stat_last_reg <= (fidx_reg == STAT_BYTES[6:0] - 7'd2);
        flast_reg <= !rst && ((in_capture && cap_last_reg) || (in_status && stat_last_reg));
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
        wr_en_q <= in_status || (in_capture && half_reg);
        wr_commit_q <= flast_reg;
        wr_len_q <= in_capture ? CAP_BYTES[6:0] + 7'd1 : STAT_BYTES[6:0] + 7'd1;
    end
    assign wr_addr = wr_addr_q;
    assign wr_data = wr_data_q;
    assign wr_en = wr_en_q;
    assign wr_commit = wr_commit_q;
    assign wr_len = wr_len_q;

    // ------------------------------------------------------------ decisions
    // the decisions' common terms, kept as nets so each decision is two LUT levels (left to
    // itself, synthesis chains them through LUTs it shares with the status bookkeeping)
    (* keep *) wire writer_free = idle && !wr_commit_q && !go_stat_reg && !rst;
    (* keep *) wire cap_ready = cap_pending_reg && !go_cap_reg && !go_drop_reg;
    (* keep *) wire stat_ready = status_due && !cap_pending_reg && !go_cap_reg && !go_drop_reg;

    // a clock ahead; a capture goes first (the commit of the frame before must have landed:
    // `full` is decided on it)
    always @(posedge clk) begin
        go_cap_reg <= writer_free && cap_ready && !queue_full;
        go_drop_reg <= writer_free && cap_ready && queue_full;
        go_stat_reg <= writer_free && stat_ready && !queue_full;
        done_reg <= go_drop_reg || (in_capture && flast_reg);
        if (frame_start) cap_pending_reg <= 1'b1;
        if (go_drop_reg || go_cap_reg) cap_pending_reg <= 1'b0;
        if (rst) cap_pending_reg <= 1'b0;
    end

    // the slot counters and the chain's shift, by state
    always @(posedge clk) begin
        if (idle) begin
            fidx_reg <= 7'd0;
            half_reg <= 1'b0;
            slot_ahead_reg <= go_cap_reg ? 8'd3 : 8'd2;
            shift_ahead_reg <= CAP_DATA[1];
        end
        if (in_capture) begin
            half_reg <= ~half_reg;
            if (half_reg) fidx_reg <= fidx_reg + 7'd1;
            else lo_reg <= nibble;
            slot_ahead_reg <= slot_ahead_reg + 8'd1;
            shift_ahead_reg <= data_ahead_reg;
        end
        if (in_status) fidx_reg <= fidx_reg + 7'd1;
        shift_reg <= chain_shift_next;
    end

`ifdef FORMAL
    // The state is one-hot; every register that shadows another equals it on every clock: the
    // slot counters, the CAP_DATA read-ahead (data_ahead_reg, shift_ahead_reg, shift_reg are
    // CAP_DATA of the slot two, one and zero ahead), the registered last-slot compares and
    // flast_reg, first_reg (the type byte), the STATUS word selects and the write port (the
    // state a clock ago). Frame level: no write while the queue is full; a frame's bytes go to
    // addresses 0, 1, 2 ... in turn, the first is its type byte, the commit comes with its last
    // byte and its length; a CAPTURE's padding nibbles are zero. Reset may come on any clock.
    // The queue's full flag rises only the clock after a commit (frame_queue's thermometer).
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) if (!f_past_valid) assume (rst);
    reg f_rst_q = 1'b1;
    reg f_full_q = 1'b0;
    reg f_commit_q = 1'b0;
    always @(posedge clk) begin
        f_rst_q <= rst;
        f_full_q <= queue_full;
        f_commit_q <= wr_commit_q;
    end
    always @(*) if (queue_full && !f_full_q) assume (f_commit_q);

    wire [7:0] f_slot = {fidx_reg, half_reg};
    // the state and the write port a clock ago
    reg       f_status_q = 1'b0;
    reg       f_capture_q = 1'b0;
    reg [6:0] f_fidx_q = 7'd0;
    reg       f_half_q = 1'b0;
    reg       f_flast_q = 1'b0;
    always @(posedge clk) begin
        f_status_q <= in_status;
        f_capture_q <= in_capture;
        f_fidx_q <= fidx_reg;
        f_half_q <= half_reg;
        f_flast_q <= flast_reg;
    end
    // the next address of this frame (0 after a commit or a reset)
    reg [6:0] f_next_addr = 7'd0;
    always @(posedge clk) begin
        if (f_rst_q || wr_commit) f_next_addr <= 7'd0;
        else if (wr_en) f_next_addr <= wr_addr + 7'd1;
    end

    always @(*) if (f_past_valid) begin
        assert (state_reg == IDLE || state_reg == STATUS || state_reg == CAPTURE);
        // the decisions: at most one, each from idle with the counters at the frame's start
        assert (go_cap_reg + go_drop_reg + go_stat_reg <= 1);
        if (go_cap_reg || go_drop_reg || go_stat_reg) begin
            assert (idle && !flast_reg && !wr_commit_q);
            assert (fidx_reg == 7'd0 && slot_ahead_reg == 8'd2);
        end
        if (go_cap_reg || go_stat_reg) assert (!queue_full);
        if (idle) assert (!flast_reg);
        if (wr_commit_q) assert (idle);
        if (!in_capture) assert (!shift_reg);
        if (in_capture) begin
            assert (f_slot <= CAP_LAST);
            assert (slot_ahead_reg == f_slot + 8'd3);
            assert (data_ahead_reg == CAP_DATA[f_slot + 8'd2]);
            assert (shift_ahead_reg == CAP_DATA[f_slot + 8'd1]);
            assert (shift_reg == CAP_DATA[f_slot]);
            assert (cap_last_reg == (f_slot == CAP_LAST - 8'd1));
            assert (flast_reg == (f_slot == CAP_LAST));
            assert (first_reg == (fidx_reg == 7'd0));
            if (half_reg && !CAP_DATA[{fidx_reg, 1'b0}]) assert (lo_reg == 4'd0);
            assert (!queue_full);
        end
        if (in_status) begin
            assert (fidx_reg <= STAT_BYTES[6:0]);
            assert (stat_last_reg == (fidx_reg == STAT_BYTES[6:0] - 7'd1));
            assert (flast_reg == (fidx_reg == STAT_BYTES[6:0]));
            assert (first_reg == (fidx_reg == 7'd0));
            assert (shifting_reg == (fidx_reg[1:0] != 2'd0));
            assert (word_sel_reg == 8'd1 << ((fidx_reg + 7'd1) >> 2));
            assert (load_sel_reg == ((fidx_reg[1:0] == 2'd0) ? 8'd1 << (fidx_reg >> 2) : 8'd0));
            assert (!queue_full);
        end
        // the write port is the state a clock ago
        assert (wr_commit_q == f_flast_q);
        assert (wr_en_q == (f_status_q || (f_capture_q && f_half_q)));
        if (wr_en_q) assert (wr_addr_q == f_fidx_q);
        if (wr_en_q) assert (wr_len_q == (f_capture_q ? CAP_BYTES[6:0] + 7'd1
                                                     : STAT_BYTES[6:0] + 7'd1));
        // frames whole: the next address follows the slot (a frame never starts within two
        // clocks of a reset)
        if (!idle || go_cap_reg || go_stat_reg) assert (!f_rst_q);
        if (idle && !wr_en && !f_rst_q) assert (f_next_addr == 7'd0);
        if (in_status) assert (f_next_addr == (fidx_reg == 7'd0 ? 7'd0 : fidx_reg - 7'd1));
        if (in_capture)
            assert (f_next_addr == (half_reg || fidx_reg == 7'd0 ? fidx_reg : fidx_reg - 7'd1));
        // frames whole
        if (wr_en) assert (!queue_full);
        if (wr_en && !f_rst_q) assert (wr_addr == f_next_addr);
        if (wr_commit) assert (wr_en && wr_addr + 7'd1 == wr_len);
        if (wr_commit) assert (wr_len == CAP_BYTES[6:0] + 7'd1 || wr_len == STAT_BYTES[6:0] + 7'd1);
        if (wr_en && wr_addr == 7'd0)
            assert (wr_data == (wr_len == CAP_BYTES[6:0] + 7'd1 ? CCPU_CAPTURE_TYPE
                                                               : CCPU_STATUS_TYPE));
        if (wr_en && wr_addr != 7'd0 && wr_len == CAP_BYTES[6:0] + 7'd1) begin
            if (!CAP_DATA[{wr_addr, 1'b0}]) assert (wr_data[3:0] == 4'd0);
            if (!CAP_DATA[{wr_addr, 1'b1}]) assert (wr_data[7:4] == 4'd0);
        end
    end
    // A CAPTURE's header fields, as they were while idle (held from frame_start on), land in
    // their bytes. The lemmas: after the slots before s, PREFIX[s] nibbles have left the
    // chain, and hdr_reg's low nibbles are the snapshot's rest (f_hdr, loaded as hdr_reg is).
    localparam integer HDR_N = HDR_W / 4;
    function automatic [8*256-1:0] f_prefix_table(input integer unused);
        integer fs;
        integer fn;
        begin
            f_prefix_table = {8*256{1'b0}};
            fn = 0;
            for (fs = 0; fs < 256; fs = fs + 1) begin
                f_prefix_table[8*fs +: 8] = fn[7:0];
                fn = fn + CAP_DATA[fs];
            end
        end
    endfunction
    localparam [8*256-1:0] PREFIX = f_prefix_table(0);
    wire [7:0] f_shifts = PREFIX[8*f_slot +: 8];
    wire [7:0] f_lo_shifts = PREFIX[8*{fidx_reg, 1'b0} +: 8];
    reg [HDR_W-1:0] f_hdr = {HDR_W{1'b0}};
    reg [3:0]       f_laser = 4'd0;
    reg [7:0]       f_flags = 8'd0;
    reg [W-1:0]     f_rev = {W{1'b0}};
    reg [W-1:0]     f_start = {W{1'b0}};
    always @(posedge clk) if (idle) begin
        f_hdr <= hdr_load;
        f_laser <= laser_nibble;
        f_flags <= flags;
        f_rev <= rev_count;
        f_start <= start_count;
    end
    wire [HDR_W-1:0] f_ones = {HDR_W{1'b1}};
    wire [6:0] f_rev_at = 7'd1 + CCPU_CAPTURE_REV_COUNT_OFFSET[6:0];
    wire [6:0] f_start_at = 7'd1 + CCPU_CAPTURE_START_COUNT_OFFSET[6:0];
    wire       f_cap_byte = f_past_valid && wr_en && wr_len == CAP_BYTES[6:0] + 7'd1;
    always @(*) if (f_past_valid) begin
        assert (f_hdr[4*POS_LASER +: LASER_BITS] == f_laser);
        assert (f_hdr[4*POS_FLAGS +: FLAGS_BITS] == f_flags);
        assert (f_hdr[4*POS_REV_COUNT +: W] == f_rev);
        assert (f_hdr[4*POS_START_COUNT +: W] == f_start);
        if (in_capture && f_shifts < HDR_N)
            assert (((hdr_reg ^ (f_hdr >> (4 * f_shifts))) & (f_ones >> (4 * f_shifts))) == 0);
        if (in_capture && half_reg && CAP_DATA[{fidx_reg, 1'b0}] && f_lo_shifts < HDR_N)
            assert (lo_reg == f_hdr[4 * f_lo_shifts +: 4]);
        if (f_cap_byte && wr_addr == 7'd1 + CCPU_CAPTURE_LASER_OFFSET[6:0])
            assert (wr_data == {4'd0, f_laser});
        if (f_cap_byte && wr_addr == 7'd1 + CCPU_CAPTURE_FLAGS_OFFSET[6:0])
            assert (wr_data == f_flags);
        if (f_cap_byte && wr_addr >= f_rev_at && wr_addr < f_rev_at + W / 8)
            assert (wr_data == f_rev[8 * (wr_addr - f_rev_at) +: 8]);
        if (f_cap_byte && wr_addr >= f_start_at && wr_addr < f_start_at + W / 8)
            assert (wr_data == f_start[8 * (wr_addr - f_start_at) +: 8]);
    end
    always @(*) cover (f_past_valid && wr_commit && wr_len == CAP_BYTES[6:0] + 7'd1);
    always @(*) cover (f_past_valid && wr_commit && wr_len == STAT_BYTES[6:0] + 7'd1);
`endif

endmodule

`default_nettype wire
