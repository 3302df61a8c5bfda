`timescale 1ns / 1ps
`default_nettype none

// A queue of whole frames in one block RAM: SLOTS slots of SLOT_BYTES (128) bytes. The writer fills
// the current slot (type at address 0, body after it) and commits it with its length; the
// reader streams committed frames out as payload bytes, inserting the frame sequence number
// after the type. A frame is written in a few dozen clocks, so the sequencer never waits for
// the UART; when every slot is full the writer is told so and drops the frame.
module frame_queue #(
    parameter integer SLOTS = 4
) (
    input  wire       clk,
    input  wire       rst,

    // writer: bytes into the current slot, then commit
    input  wire [6:0] wr_addr,
    input  wire [7:0] wr_data,
    input  wire       wr_en,
    input  wire       wr_commit,
    input  wire [6:0] wr_len,       // bytes in the slot: type + body
    output wire       full,

    // reader: payload bytes (type, seq, body) for slip_tx
    output wire [7:0] out_data,
    output wire       out_valid,
    output wire       out_last,
    input  wire       out_ready
);

    localparam integer SLOT_BYTES = 128;  // wr_addr is 7 bits
    localparam integer SLOT_W = $clog2(SLOTS);
    localparam integer ADDR_W = SLOT_W + 7;
    // R_SEND waits for the handshake; R_NEXT acts on it a clock later, so the reader's ready
    // only reaches the output valid and the state register
    localparam [2:0] R_IDLE = 3'd0, R_FETCH = 3'd1, R_LOAD = 3'd2, R_SEND = 3'd3, R_NEXT = 3'd4;

    reg [7:0]        mem [0:SLOTS*SLOT_BYTES-1];
    reg [7:0]        mem_q = 8'd0;
    reg [ADDR_W-1:0] rd_addr_reg = {ADDR_W{1'b0}};
    reg [6:0]        len_mem [0:SLOTS-1];

    reg [SLOT_W-1:0] wr_ptr_reg = {SLOT_W{1'b0}};
    reg [SLOT_W-1:0] rd_ptr_reg = {SLOT_W{1'b0}};
    reg [2:0]        rstate_reg;  // no initial value: reset sets it, and yosys then recodes the FSM
    reg [7:0]        idx_reg = 8'd0;        // payload byte being sent (seq is byte 1)
    reg [7:0]        seq_reg = 8'd0;
    reg [7:0]        out_data_reg = 8'd0;
    reg              out_valid_reg = 1'b0;
    reg              out_last_reg = 1'b0;

    wire [SLOT_W-1:0] wr_slot = wr_ptr_reg;
    wire [SLOT_W-1:0] rd_slot = rd_ptr_reg;
    wire [7:0] idx_next = idx_reg + 8'd1;
    // byte k of the payload is slot byte k-1 for k >= 2 (seq is inserted at 1), so the address
    // fetched for byte idx_reg + 1 is idx_reg
    reg [6:0]  len_reg = 7'd0;   // the frame being sent: its slot's length, latched at its start
    reg        last_reg = 1'b0;  // idx_reg is the frame's last byte, known a clock before R_LOAD
    reg        at_seq_reg = 1'b0;  // idx_reg is the sequence number's place, likewise

    // How many slots hold a frame, as a thermometer (bit k: more than k), so that full and
    // waiting are single bits of it and each bit's next value is a shift from its neighbours:
    // two LUT levels from registers, where a pointer difference was five. A frame read out
    // frees its slot in the clock R_NEXT ends it (rd_done_reg, decided a clock ahead in R_SEND).
    reg [SLOTS-1:0] used_reg = {SLOTS{1'b0}};
    reg             rd_done_reg = 1'b0;   // R_NEXT of a frame's last byte
    wire            full_now = used_reg[SLOTS-1];
    wire            waiting = used_reg[0];
    wire            wr_advance = wr_commit && !full_now;
    wire            rd_advance = rd_done_reg;
    wire [SLOT_W-1:0] wr_ptr_next = wr_advance ? wr_ptr_reg + 1'b1 : wr_ptr_reg;
    wire            used_up = wr_advance && !rd_advance;
    wire            used_down = rd_advance && !wr_advance;
    always @(posedge clk) begin
        if (rst) used_reg <= {SLOTS{1'b0}};
        else if (used_up) used_reg <= {used_reg[SLOTS-2:0], 1'b1};
        else if (used_down) used_reg <= {1'b0, used_reg[SLOTS-1:1]};
    end
    always @(posedge clk) rd_done_reg <= !rst && (rstate_reg == R_SEND) && out_ready && out_last_reg;
    assign full = full_now;

    assign out_data = out_data_reg;
    assign out_valid = out_valid_reg;
    assign out_last = out_last_reg;

    always @(posedge clk) begin
        if (wr_en && !full) mem[{wr_slot, wr_addr}] <= wr_data;
        if (rstate_reg == R_FETCH) mem_q <= mem[rd_addr_reg];
    end

    always @(posedge clk) begin
        if (wr_commit && !full) len_mem[wr_slot] <= wr_len;
    end

    always @(posedge clk) begin
        if (rst) begin
            wr_ptr_reg <= {SLOT_W{1'b0}};
        end else begin
            wr_ptr_reg <= wr_ptr_next;
        end
    end

    // the reset comes last and touches only the control registers, so it stays off the data
    // registers' enables
    always @(posedge clk) begin
        case (rstate_reg)
            R_IDLE: if (waiting) begin
                idx_reg <= 8'd0;
                rd_addr_reg <= {rd_slot, 7'd0};
                len_reg <= len_mem[rd_slot];
                rstate_reg <= R_FETCH;
            end
            R_FETCH: begin
                last_reg <= (idx_reg == {1'b0, len_reg});
                at_seq_reg <= (idx_reg == 8'd1);
                rstate_reg <= R_LOAD;
            end
            R_LOAD: begin
                out_data_reg <= at_seq_reg ? seq_reg : mem_q;
                out_last_reg <= last_reg;
                out_valid_reg <= 1'b1;
                rstate_reg <= R_SEND;
            end
            R_SEND: if (out_ready) begin
                out_valid_reg <= 1'b0;
                rstate_reg <= R_NEXT;
            end
            R_NEXT: begin
                if (out_last_reg) begin
                    rd_ptr_reg <= rd_ptr_reg + 1'b1;
                    seq_reg <= seq_reg + 8'd1;
                    rstate_reg <= R_IDLE;
                end else begin
                    idx_reg <= idx_next;
                    rd_addr_reg <= {rd_slot, idx_reg[6:0]};
                    rstate_reg <= R_FETCH;
                end
            end
            default: rstate_reg <= R_IDLE;
        endcase
        if (rst) begin
            rd_ptr_reg <= {SLOT_W{1'b0}};
            rstate_reg <= R_IDLE;
            out_valid_reg <= 1'b0;
            seq_reg <= 8'd0;
        end
    end

`ifdef FORMAL
    // The writer's side of the contract (ccpu_top's frame writer): it writes a frame only
    // while the queue is not full (a full queue can only empty meanwhile, so a frame begun is
    // committed whole), and a slot holds at least its type byte. It may commit while full: the
    // frame is dropped. The reader's ready is free. The reset is at the start only.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) begin
        assume (rst == !f_past_valid);
        assume (!(wr_en && full));
        assume (wr_len != 7'd0);
    end

    // never overflows or underflows: the frames held, counted here, match the thermometer
    // (its shadow), the pointers' distance and the reader's state
    reg [SLOT_W:0] f_count = 0;
    always @(posedge clk) if (!rst) f_count <= f_count + wr_advance - rd_advance;
    integer f_i;
    always @(*) if (f_past_valid) begin
        assert (f_count <= SLOTS);
        for (f_i = 0; f_i < SLOTS; f_i = f_i + 1) assert (used_reg[f_i] == (f_count > f_i));
        assert (wr_ptr_reg - rd_ptr_reg == f_count[SLOT_W-1:0]);
        assert (!(rd_advance && f_count == 0));          // no frame read that was not there
        assert (rstate_reg <= R_NEXT);
        if (rstate_reg != R_IDLE) assert (f_count != 0);  // the slot being read is committed
        // the reader's shadows: out_valid is R_SEND, rd_done_reg is R_NEXT of a last byte,
        // last_reg / at_seq_reg / out_last_reg are idx_reg's comparisons
        assert (out_valid_reg == (rstate_reg == R_SEND));
        assert (rd_done_reg == (rstate_reg == R_NEXT && out_last_reg));
        if (rstate_reg != R_IDLE) assert (idx_reg <= {1'b0, len_reg});
        if (rstate_reg == R_LOAD || rstate_reg == R_SEND || rstate_reg == R_NEXT) begin
            assert (last_reg == (idx_reg == {1'b0, len_reg}));
            assert (at_seq_reg == (idx_reg == 8'd1));
        end
        if (rstate_reg == R_SEND || rstate_reg == R_NEXT)
            assert (out_last_reg == (idx_reg == {1'b0, len_reg}));
        if (rstate_reg != R_IDLE) assert (len_reg == len_mem[rd_slot]);
    end
    // the output's handshake: a byte on offer stays until it is taken
    always @(posedge clk) if (f_past_valid && $past(out_valid && !out_ready))
        assert (out_valid && out_data == $past(out_data) && out_last == $past(out_last));

`ifdef FRAME_QUEUE_ORDER
    // Frames whole and in order, by tracking one: the f_frame-th frame committed, and the byte
    // its writer last put at slot address f_addr. That frame is the f_frame-th read out, its
    // sequence number is f_frame, the tracked byte is at its place (address 0 is the type,
    // the sequence number comes next, address a >= 1 is payload byte a + 1), and it ends
    // after exactly its length + 1 bytes.
    wire [7:0] f_frame = $anyconst;
    wire [6:0] f_addr = $anyconst;
    reg  [7:0] f_written = 8'd0;      // frames committed
    reg  [7:0] f_read = 8'd0;         // frames read out
    reg  [7:0] f_idx = 8'd0;          // bytes of the frame being read, so far
    reg        f_have_byte = 1'b0;
    reg  [7:0] f_byte = 8'd0;
    reg        f_committed = 1'b0;
    reg  [6:0] f_len = 7'd0;
    wire       f_out = out_valid && out_ready;
    reg        f_read_done = 1'b0;     // the tracked frame has been read out
    always @(posedge clk) if (f_out && out_last && f_read == f_frame) f_read_done <= 1'b1;
    wire [7:0] f_place = (f_addr == 7'd0) ? 8'd0 : {1'b0, f_addr} + 8'd1;
    always @(posedge clk) if (!rst) begin
        if (!f_committed && wr_en && !full && f_written == f_frame && wr_addr == f_addr) begin
            f_have_byte <= 1'b1;
            f_byte <= wr_data;
        end
        if (wr_advance) begin
            f_written <= f_written + 8'd1;
            if (!f_committed && f_written == f_frame) begin
                f_committed <= 1'b1;
                f_len <= wr_len;
            end
        end
        if (f_out) begin
            f_idx <= out_last ? 8'd0 : f_idx + 8'd1;
            if (out_last) f_read <= f_read + 8'd1;
        end
    end
    always @(*) if (f_past_valid && f_out && f_read == f_frame && !f_read_done) begin
        assert (f_committed);
        assert (out_last == (f_idx == {1'b0, f_len}));
        if (f_idx == 8'd1) assert (out_data == f_frame);
        if (f_have_byte && f_addr < f_len && f_idx == f_place) assert (out_data == f_byte);
    end
    // lemmas that keep each step's work small: the reader's registers against the counts
    // here, and the tracked frame's byte and length in its slot until it is read out
    wire       f_ending = (rstate_reg == R_NEXT) && out_last_reg;  // f_read has counted it
    wire [SLOT_W-1:0] f_slot = f_frame[SLOT_W-1:0];
    always @(*) if (f_past_valid) begin
        assert (wr_ptr_reg == f_written[SLOT_W-1:0]);
        assert (rd_ptr_reg + f_ending == f_read[SLOT_W-1:0]);
        assert (seq_reg + f_ending == f_read);
        assert (f_written - f_read == {{(8-SLOT_W-1){1'b0}}, f_count} - rd_done_reg);
        if (rstate_reg == R_IDLE) assert (f_idx == 8'd0);
        if (rstate_reg == R_FETCH || rstate_reg == R_LOAD || rstate_reg == R_SEND) begin
            assert (f_idx == idx_reg);
            assert (rd_addr_reg == {rd_slot, (idx_reg == 8'd0) ? 7'd0 : idx_reg[6:0] - 7'd1});
        end
        if (rstate_reg == R_NEXT) assert (f_idx == (out_last_reg ? 8'd0 : idx_reg + 8'd1));
        if (rstate_reg == R_LOAD || rstate_reg == R_SEND) assert (mem_q == mem[rd_addr_reg]);
        if (rstate_reg == R_SEND) assert (out_data_reg == (at_seq_reg ? seq_reg : mem_q));
        if (f_have_byte && !f_read_done) assert (mem[{f_slot, f_addr}] == f_byte);
        if (f_committed && !f_read_done) assert (len_mem[f_slot] == f_len);
        // the tracked frame is still to come, in the queue, or read out (the counts wrap)
        if (f_have_byte && !f_committed) assert (f_written == f_frame);
        if (f_read_done) assert (f_committed);
        if (!f_committed) assert (f_frame - f_read >= f_written - f_read);
        if (f_committed && !f_read_done) assert (f_frame - f_read < f_written - f_read);
    end
    always @(*) cover (f_past_valid && f_out && out_last && f_read == 8'd1 && f_idx == 8'd2);
`endif
`endif

endmodule

`default_nettype wire
