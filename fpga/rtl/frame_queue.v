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

endmodule

`default_nettype wire
