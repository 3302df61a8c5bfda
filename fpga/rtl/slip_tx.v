`timescale 1ns / 1ps
`default_nettype none

// Frame encoder for the shared framing (protocol/framing.toml): END, SLIP-stuffed payload and
// CRC-16/CCITT-FALSE (high byte first), END. The CRC is computed on the fly, one byte per clock,
// so no frame is buffered here. Payload bytes come in with in_last on the final one.
// For timing, both handshakes start at registers: in_ready is a state bit, and the output
// register is refilled only once it is empty (out_ready is not looked at), so neither side's
// ready reaches the other. A byte takes a few clocks, far less than the UART's byte time.
module slip_tx (
    input  wire       clk,
    input  wire       rst,

    // payload bytes of one frame (type, seq, body)
    input  wire [7:0] in_data,
    input  wire       in_valid,
    input  wire       in_last,
    output wire       in_ready,

    // bytes for the UART
    output wire [7:0] out_data,
    output wire       out_valid,
    input  wire       out_ready
);

    /* verilator lint_off UNUSEDPARAM */
    `include "ccpu_protocol.vh"
    /* verilator lint_on UNUSEDPARAM */

    // TAKE: take a payload byte; CHECK: its stuffing flags settle; STUFF: put it (or ESC) out;
    // ESC: the escape code; CRC_HI/CRC_LO: load a CRC byte into the byte register.
    localparam [2:0] S_IDLE = 3'd0, S_TAKE = 3'd1, S_CHECK = 3'd2, S_STUFF = 3'd3, S_ESC = 3'd4,
                     S_CRC_HI = 3'd5, S_CRC_LO = 3'd6, S_END = 3'd7;

    reg [2:0]  state_reg;  // no initial value: reset sets it, and yosys then recodes the FSM
    // what byte_reg holds, so the state after it is a constant (and yosys can recode the FSM)
    localparam [1:0] K_DATA = 2'd0, K_LAST = 2'd1, K_CRC_HI = 2'd2, K_CRC_LO = 2'd3;
    reg [1:0]  kind_reg = K_DATA;
    reg [7:0]  byte_reg = 8'd0;          // the byte to send, before stuffing
    reg        special_reg = 1'b0;       // byte_reg is END or ESC (a clock behind byte_reg)
    reg        is_end_reg = 1'b0;        // byte_reg is END (a clock behind byte_reg)
    reg [15:0] crc_reg = FRAME_CRC_INIT;
    reg [7:0]  out_data_reg = 8'd0;
    reg        out_valid_reg = 1'b0;

    wire out_free = !out_valid_reg;

    assign in_ready = (state_reg == S_TAKE);
    assign out_data = out_data_reg;
    assign out_valid = out_valid_reg;

    `include "frame_crc.vh"

    always @(posedge clk) begin
        special_reg <= (byte_reg == SLIP_END) || (byte_reg == SLIP_ESC);
        is_end_reg <= (byte_reg == SLIP_END);
    end

    // once byte_reg is out: the next payload byte, the CRC's bytes, then the closing END
    task next_after_byte;
        begin
            case (kind_reg)
                K_DATA: state_reg <= S_TAKE;
                K_LAST: state_reg <= S_CRC_HI;
                K_CRC_HI: state_reg <= S_CRC_LO;
                default: state_reg <= S_END;
            endcase
        end
    endtask

    // the reset comes last and touches only the control registers, so it stays off the data
    // registers' enables
    always @(posedge clk) begin
        if (out_valid_reg && out_ready) out_valid_reg <= 1'b0;
        case (state_reg)
            S_IDLE: if (in_valid && out_free) begin
                out_data_reg <= SLIP_END;
                out_valid_reg <= 1'b1;
                crc_reg <= FRAME_CRC_INIT;
                state_reg <= S_TAKE;
            end
            S_TAKE: if (in_valid) begin
                byte_reg <= in_data;
                crc_reg <= crc_byte(crc_reg, in_data);
                kind_reg <= in_last ? K_LAST : K_DATA;
                state_reg <= S_CHECK;
            end
            S_CHECK: state_reg <= S_STUFF;
            S_STUFF: if (out_free) begin
                out_valid_reg <= 1'b1;
                out_data_reg <= special_reg ? SLIP_ESC : byte_reg;
                if (special_reg) state_reg <= S_ESC;
                else next_after_byte;
            end
            S_ESC: if (out_free) begin
                out_valid_reg <= 1'b1;
                out_data_reg <= is_end_reg ? SLIP_ESC_END : SLIP_ESC_ESC;
                next_after_byte;
            end
            S_CRC_HI: begin
                byte_reg <= crc_reg[15:8];
                kind_reg <= K_CRC_HI;
                state_reg <= S_CHECK;
            end
            S_CRC_LO: begin
                byte_reg <= crc_reg[7:0];
                kind_reg <= K_CRC_LO;
                state_reg <= S_CHECK;
            end
            default: if (out_free) begin  // S_END
                out_data_reg <= SLIP_END;
                out_valid_reg <= 1'b1;
                state_reg <= S_IDLE;
            end
        endcase
        if (rst) begin
            state_reg <= S_IDLE;
            out_valid_reg <= 1'b0;
        end
    end

`ifdef FORMAL
    // The bytes handed to the UART, decoded by a SLIP receiver here: every frame opens with
    // END, holds END only as its closing byte, escapes every END and ESC (an ESC is always
    // followed by ESC_END or ESC_ESC), decodes to the payload bytes taken, in order (one byte
    // at an arbitrary position is tracked), then the CRC register's two bytes as the last
    // payload byte left it, high first, and closes after exactly that. (What crc_byte computes
    // is the shared frame_crc.vh, checked against the framing vectors by the cocotb benches;
    // two CRCs of free data compared here would be XOR chains a SAT solver cannot follow.)
    // The reset is at the start only.
    reg f_past_valid = 1'b0;
    always @(posedge clk) f_past_valid <= 1'b1;
    always @(*) assume (rst == !f_past_valid);

    wire [7:0] f_k = $anyconst;       // the payload position whose byte is tracked
    reg  [7:0] f_k_byte = 8'd0;
    reg  [7:0] f_in_n = 8'd0;         // payload bytes taken in this frame
    reg        f_in_last = 1'b0;      // its last byte is taken
    wire       f_take = in_valid && in_ready && !rst;
    wire       f_put = out_valid && out_ready && !rst;

    localparam [1:0] F_OUT = 2'd0, F_IN = 2'd1, F_ESC = 2'd2;
    reg [1:0]  f_rx = F_OUT;
    reg [7:0]  f_out_n = 8'd0;        // bytes decoded in this frame (payload, then CRC)
    reg [15:0] f_crc_want = 16'd0;   // crc_reg once the frame's last byte is in
    reg        f_last_in = 1'b0;
    wire       f_decoded = f_put && ((f_rx == F_IN && out_data != SLIP_END && out_data != SLIP_ESC)
                                     || f_rx == F_ESC);
    wire [7:0] f_byte = (f_rx == F_ESC) ? (out_data == SLIP_ESC_END ? SLIP_END : SLIP_ESC)
                                        : out_data;
    wire       f_close = f_put && f_rx == F_IN && out_data == SLIP_END;

    always @(posedge clk) begin
        if (f_take) begin
            if (f_in_n == f_k) f_k_byte <= in_data;
            f_in_n <= f_in_n + 8'd1;
            f_in_last <= in_last;
        end
        if (f_close) begin
            f_in_n <= 8'd0;
            f_in_last <= 1'b0;
        end
        if (f_put) begin
            case (f_rx)
                F_OUT: begin
                    f_rx <= F_IN;
                    f_out_n <= 8'd0;
                end
                F_IN: if (out_data == SLIP_END) f_rx <= F_OUT;
                      else if (out_data == SLIP_ESC) f_rx <= F_ESC;
                default: f_rx <= F_IN;
            endcase
        end
        if (f_decoded) f_out_n <= f_out_n + 8'd1;
        f_last_in <= f_take && in_last;
        if (f_last_in) f_crc_want <= crc_reg;
    end

    always @(*) if (f_past_valid) begin
        assert (!(f_take && f_close));  // a frame's bytes are taken only between its ENDs
        if (f_put && f_rx == F_OUT) assert (out_data == SLIP_END);
        if (f_put && f_rx == F_ESC) assert (out_data == SLIP_ESC_END || out_data == SLIP_ESC_ESC);
        if (f_decoded) begin
            // a byte is out only after it was taken; the two CRC bytes follow the last one
            assert (f_out_n < f_in_n || (f_in_last && f_out_n < f_in_n + 8'd2));
            if (f_out_n == f_k && f_k < f_in_n) assert (f_byte == f_k_byte);
            if (f_in_last && f_out_n == f_in_n) assert (f_byte == f_crc_want[15:8]);
            if (f_in_last && f_out_n == f_in_n + 8'd1) assert (f_byte == f_crc_want[7:0]);
        end
        if (f_close) begin
            assert (f_in_last && f_out_n == f_in_n + 8'd2);
        end
    end
    // lemmas that keep the solver's work per step small: the decoder is at most two bytes
    // behind the payload taken, and the byte being stuffed is the last one taken
    wire f_data_kind = (kind_reg == K_DATA) || (kind_reg == K_LAST);
    wire f_stuffing = (state_reg == S_CHECK) || (state_reg == S_STUFF) || (state_reg == S_ESC);
    always @(*) if (f_past_valid) begin
        if (f_rx != F_OUT) assert (f_in_n <= f_out_n + 8'd2);
        if (f_rx != F_OUT) assert (f_out_n <= f_in_n + 8'd2);
        if (state_reg == S_TAKE || state_reg == S_IDLE) assert (!f_in_last || state_reg == S_IDLE);
        if (f_stuffing && f_data_kind) begin
            assert (f_in_n != 8'd0);
            assert (f_in_last == (kind_reg == K_LAST));
            if (f_in_n - 8'd1 == f_k) assert (byte_reg == f_k_byte);
        end
    end
    // k-induction's lemmas. The byte on offer (out_valid, not yet taken) obeys what a taken
    // byte must, so the UART may hold it back any number of clocks; the decoder's state once
    // it is taken (f_eff_*) is tied to the state, the byte's kind, the stuffing flags and the
    // CRC: each state has one place in the frame. Frames are at most F_MAX payload bytes (the
    // CCPU's longest is 72), so the counts never wrap.
    localparam [7:0] F_MAX = 8'd200;
    always @(*) if (f_take && f_in_n == F_MAX - 8'd1) assume (in_last);
    wire       f_pend = out_valid && f_past_valid;
    wire       f_pdec = f_pend && ((f_rx == F_IN && out_data != SLIP_END && out_data != SLIP_ESC)
                                   || f_rx == F_ESC);
    reg [1:0]  f_eff_rx;
    reg [7:0]  f_eff_n;
    always @(*) begin
        f_eff_rx = f_rx;
        f_eff_n = f_out_n;
        if (f_pend)
            case (f_rx)
                F_OUT: begin
                    f_eff_rx = F_IN;
                    f_eff_n = 8'd0;
                end
                F_IN: if (out_data == SLIP_END) f_eff_rx = F_OUT;
                      else if (out_data == SLIP_ESC) f_eff_rx = F_ESC;
                default: f_eff_rx = F_IN;
            endcase
        if (f_pdec) f_eff_n = f_out_n + 8'd1;
    end
    wire f_special = (byte_reg == SLIP_END) || (byte_reg == SLIP_ESC);
    always @(*) if (f_past_valid) begin
        assert (f_rx != 2'd3);
        assert (kind_reg != K_DATA || !f_in_last || !f_stuffing);
        assert (f_in_n <= F_MAX && (f_in_n != F_MAX || f_in_last));
        if (f_pend && f_rx == F_OUT) assert (out_data == SLIP_END);
        if (f_pend && f_rx == F_ESC) assert (out_data == SLIP_ESC_END || out_data == SLIP_ESC_ESC);
        if (f_pend && f_rx == F_IN && out_data == SLIP_END)
            assert (f_in_last && f_out_n == f_in_n + 8'd2);
        if (f_pdec) begin
            if (f_out_n == f_k && f_k < f_in_n) assert (f_byte == f_k_byte);
            if (f_in_last && f_out_n == f_in_n) assert (f_byte == f_crc_want[15:8]);
            if (f_in_last && f_out_n == f_in_n + 8'd1) assert (f_byte == f_crc_want[7:0]);
        end
        if (f_last_in) assert (state_reg == S_CHECK && kind_reg == K_LAST);
        if (f_in_last && !f_last_in) assert (crc_reg == f_crc_want);
        if (state_reg == S_STUFF || state_reg == S_ESC)
            assert (special_reg == f_special && is_end_reg == (byte_reg == SLIP_END));
        if (state_reg == S_ESC) assert (f_special);
        case (state_reg)
            S_IDLE: begin
                assert (f_eff_rx == F_OUT);
                if (!f_pend) assert (f_in_n == 8'd0 && !f_in_last);
            end
            S_TAKE: begin
                assert (f_eff_rx == F_IN && f_eff_n == f_in_n && !f_in_last);
            end
            S_CHECK, S_STUFF, S_ESC: begin
                assert (f_eff_rx == (state_reg == S_ESC ? F_ESC : F_IN));
                case (kind_reg)
                    K_DATA, K_LAST: begin
                        assert (f_eff_n + 8'd1 == f_in_n);
                    end
                    K_CRC_HI: begin
                        assert (f_in_last && f_eff_n == f_in_n && byte_reg == f_crc_want[15:8]);
                    end
                    default: begin
                        assert (f_in_last && f_eff_n == f_in_n + 8'd1
                                && byte_reg == f_crc_want[7:0]);
                    end
                endcase
            end
            S_CRC_HI: begin
                assert (f_eff_rx == F_IN && f_in_last && kind_reg == K_LAST && f_eff_n == f_in_n);
            end
            S_CRC_LO: begin
                assert (f_eff_rx == F_IN && f_in_last && kind_reg == K_CRC_HI
                        && f_eff_n == f_in_n + 8'd1);
            end
            default: begin
                assert (f_eff_rx == F_IN && f_in_last && kind_reg == K_CRC_LO
                        && f_eff_n == f_in_n + 8'd2);
            end
        endcase
    end
    // the UART's handshake: a byte on offer stays until it is taken
    always @(posedge clk) if (f_past_valid && !$past(rst) && $past(out_valid && !out_ready))
        assert (out_valid && out_data == $past(out_data));

    // a frame with an escaped byte in it closes
    reg f_escaped = 1'b0;
    always @(posedge clk) if (f_put && f_rx == F_ESC) f_escaped <= 1'b1;
    always @(*) cover (f_close && f_escaped && f_out_n == 8'd4);
`endif

endmodule

`default_nettype wire
