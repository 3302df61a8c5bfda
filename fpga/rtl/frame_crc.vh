// CRC-16/CCITT-FALSE over one byte, MSB first (protocol/framing.toml). Included inside the
// modules that frame or check bytes, after ccpu_protocol.vh (which defines FRAME_CRC_POLY).
function [15:0] crc_byte(input [15:0] crc, input [7:0] data);
    integer i;
    reg [15:0] c;
    begin
        c = crc ^ {data, 8'h00};
        for (i = 0; i < 8; i = i + 1)
            c = c[15] ? ({c[14:0], 1'b0} ^ FRAME_CRC_POLY) : {c[14:0], 1'b0};
        crc_byte = c;
    end
endfunction
