`timescale 1ns / 1ps
`default_nettype none

// Frame encoder for the shared framing (protocol/framing.toml): END, SLIP-stuffed payload and
// CRC-16/CCITT-FALSE (high byte first), END. The CRC is computed on the fly, one byte per clock,
// so no frame is buffered here. Payload bytes come in with in_last on the final one.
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

    localparam [2:0] S_IDLE = 3'd0, S_DATA = 3'd1, S_ESC = 3'd2, S_CRC_HI = 3'd3,
                     S_CRC_LO = 3'd4, S_END = 3'd5;

    reg [2:0]  state_reg = S_IDLE;
    reg [2:0]  after_esc_reg = S_DATA;  // where to go once the escaped byte is out
    reg [7:0]  esc_code_reg = 8'd0;
    reg [15:0] crc_reg = FRAME_CRC_INIT;
    reg [7:0]  out_data_reg = 8'd0;
    reg        out_valid_reg = 1'b0;

    wire out_free = !out_valid_reg || out_ready;

    assign in_ready = (state_reg == S_DATA) && out_free;
    assign out_data = out_data_reg;
    assign out_valid = out_valid_reg;

    `include "frame_crc.vh"

    wire [15:0] crc_next = crc_byte(crc_reg, in_data);

    // Put `byte` on the output, stuffed, and continue in `next` once it is out.
    task emit(input [7:0] byte_in, input [2:0] next);
        begin
            out_valid_reg <= 1'b1;
            if (byte_in == SLIP_END || byte_in == SLIP_ESC) begin
                out_data_reg <= SLIP_ESC;
                esc_code_reg <= (byte_in == SLIP_END) ? SLIP_ESC_END : SLIP_ESC_ESC;
                after_esc_reg <= next;
                state_reg <= S_ESC;
            end else begin
                out_data_reg <= byte_in;
                state_reg <= next;
            end
        end
    endtask

    // the reset comes last and touches only the control registers, so it stays off the data
    // registers' enables
    always @(posedge clk) begin
        if (out_free) begin
            out_valid_reg <= 1'b0;
            case (state_reg)
                S_IDLE: if (in_valid) begin
                    out_data_reg <= SLIP_END;
                    out_valid_reg <= 1'b1;
                    crc_reg <= FRAME_CRC_INIT;
                    state_reg <= S_DATA;
                end
                S_DATA: if (in_valid) begin
                    crc_reg <= crc_next;
                    emit(in_data, in_last ? S_CRC_HI : S_DATA);
                end
                S_ESC: begin
                    out_data_reg <= esc_code_reg;
                    out_valid_reg <= 1'b1;
                    state_reg <= after_esc_reg;
                end
                S_CRC_HI: emit(crc_reg[15:8], S_CRC_LO);
                S_CRC_LO: emit(crc_reg[7:0], S_END);
                S_END: begin
                    out_data_reg <= SLIP_END;
                    out_valid_reg <= 1'b1;
                    state_reg <= S_IDLE;
                end
                default: state_reg <= S_IDLE;
            endcase
        end
        if (rst) begin
            state_reg <= S_IDLE;
            out_valid_reg <= 1'b0;
            crc_reg <= FRAME_CRC_INIT;
        end
    end

endmodule

`default_nettype wire
