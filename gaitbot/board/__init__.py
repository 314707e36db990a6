"""Host side of the firmware link: upload a gait table to the board, commit, play, stop, status.

The board (``firmware/``) stores a *gait table*, goal ticks already converted on the host, and
plays it on the servo bus by itself at power-on. This package builds the table, frames the
commands of ``firmware/PROTOCOL.md`` and talks to the board over a serial port (pyserial)::

    from gaitbot.board import PROTO_DXL2, Board, GaitTable
    table = GaitTable(protocol=PROTO_DXL2, goal_address=116, goal_size=4, baud=1_000_000,
                      pose_ms=333, servo_ids=(1, 2), ticks=((2048, 2048), (2200, 1900)))
    with Board("/dev/ttyACM0") as board:
        board.upload(table)          # upload_begin, chunks, commit, then status to verify
        board.play()

Rooms: ``link`` (frames, the CRC, the board's replies, ``BoardError``), ``table`` (the gait
table's codec and the firmware's checks, the fault watch, ``table_from_calibration``) and
``client`` (``Board``, and what to do when its port is lost). The protocol's constants, codes
and messages come from ``gaitbot.board_protocol``, generated from ``firmware/protocol.toml``
with the C header the firmware uses; the shared test vectors (``firmware/vectors/``) hold
frames, tables and status replies made by each side for the other.
"""

from gaitbot.board.client import Board, BoardPortLost, board_loss_guard, stop_after_port_loss
from gaitbot.board.link import BoardError, Frame, FrameReader, Hello, Status, encode_frame
from gaitbot.board.table import (
    DEFAULT_RAMP_MS,
    PROTO_DXL1,
    PROTO_DXL2,
    PROTO_FEETECH,
    FaultWatch,
    GaitTable,
    TableError,
    table_from_calibration,
    watch_for,
)

__all__ = ["Board", "BoardPortLost", "board_loss_guard", "stop_after_port_loss", "BoardError", "Frame",
           "FrameReader", "Hello", "Status", "encode_frame", "DEFAULT_RAMP_MS", "PROTO_DXL1", "PROTO_DXL2",
           "PROTO_FEETECH", "FaultWatch", "GaitTable", "TableError", "table_from_calibration", "watch_for"]
