"""ArduPilot's DataFlash binary log format (libraries/AP_Logger/LogStructure.h).

A log is a sequence of messages, each ``0xA3 0x95 TYPE`` followed by the fields of TYPE
packed little-endian without padding. Message 128, FMT, defines every type (its own
definition is the first message of a file): Type B, Length B (whole message, header
included), Name n (char[4]), Format N (char[16]), Columns Z (char[64]). UNIT and MULT map
one character to a unit name and a multiplier; FMTU gives, per type, one unit character and
one multiplier character per field. pymavlink's DFReader, mavlogdump.py, MAVExplorer and the
web log viewers read the format from these headers alone.

Format characters (struct codes): a int16[32], b int8, B uint8, h int16, H uint16, i int32,
I uint32, f float, d double, n char[4], N char[16], Z char[64], c int16 * 100, C uint16 * 100,
e int32 * 100, E uint32 * 100, L int32 latitude/longitude [1e-7 deg], M uint8 flight mode,
q int64, Q uint64.

The messages, fields, units and multipliers below are ArduPilot Copter's; their type numbers
are this firmware's own (a reader learns them from FMT, as it does for ArduPilot's logs).
"""

from __future__ import annotations

import struct

HEAD_BYTE1 = 0xA3
HEAD_BYTE2 = 0x95
LOG_FORMAT_MSG = 128

FORMAT_CODES: dict[str, str] = {
    "a": "32h", "b": "b", "B": "B", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f",
    "d": "d", "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H", "e": "i", "E": "I",
    "L": "i", "M": "B", "q": "q", "Q": "Q",
}
"""DataFlash format character -> Python struct code."""

UNITS: tuple[tuple[str, str], ...] = (
    ("-", ""), ("?", "UNKNOWN"), ("A", "A"), ("d", "deg"), ("b", "B"), ("k", "deg/s"),
    ("D", "deglatitude"), ("E", "rad/s"), ("G", "Gauss"), ("h", "degheading"), ("i", "A.s"),
    ("J", "W.s"), ("L", "rad/s/s"), ("m", "m"), ("n", "m/s"), ("o", "m/s/s"), ("O", "degC"),
    ("%", "%"), ("S", "satellites"), ("s", "s"), ("r", "rad"), ("U", "deglongitude"),
    ("v", "V"), ("P", "Pa"), ("w", "Ohm"), ("Y", "us"), ("z", "Hz"), ("#", "instance"),
)
"""UNIT records: ArduPilot's unit characters (log_Units) that this log uses."""

MULTIPLIERS: tuple[tuple[str, float], ...] = (
    ("-", 0.0), ("?", 1.0), ("2", 1e2), ("1", 1e1), ("0", 1e0), ("A", 1e-1), ("B", 1e-2),
    ("C", 1e-3), ("D", 1e-4), ("E", 1e-5), ("F", 1e-6), ("G", 1e-7), ("!", 3.6),
    ("/", 3600.0),
)
"""MULT records: ArduPilot's multiplier characters (log_Multipliers): the raw value times
the multiplier is in the unit (e.g. TimeUS, unit s, multiplier F = 1e-6)."""


class LogStructure:
    """One message type: its number, name, format characters, column labels, and one unit
    and one multiplier character per column. ``packer`` packs the fields (no header)."""

    def __init__(self, msg_type: int, name: str, fmt: str, labels: str, units: str,
                 multipliers: str) -> None:
        columns = labels.split(",")
        if not (len(fmt) == len(columns) == len(units) == len(multipliers)):
            raise ValueError(f"{name}: format, labels, units and multipliers differ in length")
        if len(name) > 4 or len(fmt) > 16 or len(labels) > 64:
            raise ValueError(f"{name}: name, format or labels too long for FMT")
        self.msg_type = msg_type
        self.name = name
        self.format = fmt
        self.labels = labels
        self.units = units
        self.multipliers = multipliers
        self.header = bytes((HEAD_BYTE1, HEAD_BYTE2, msg_type))
        self.packer = struct.Struct("<" + "".join(FORMAT_CODES[c] for c in fmt))
        self.length = 3 + self.packer.size

    def encode(self, *fields: object) -> bytes:
        """The whole message: header and packed fields."""
        return self.header + self.packer.pack(*fields)


def _pid(msg_type: int, name: str) -> LogStructure:
    return LogStructure(msg_type, name, "QfffffffffB",
                        "TimeUS,Tar,Act,Err,P,I,D,FF,Dmod,SRate,Limit",
                        "s----------", "F----------")


def _psc(msg_type: int, axis: str) -> LogStructure:
    a = axis
    return LogStructure(msg_type, "PSC" + a, "Qffffffff",
                        f"TimeUS,TP{a},P{a},DV{a},TV{a},V{a},DA{a},TA{a},A{a}",
                        "smmnnnooo", "F00000000")


_RC_LABELS = "TimeUS," + ",".join(f"C{i}" for i in range(1, 15))

FMT = LogStructure(LOG_FORMAT_MSG, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns",
                   "-b---", "-----")
UNIT = LogStructure(177, "UNIT", "QbZ", "TimeUS,Id,Label", "s--", "F--")
FMTU = LogStructure(178, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---")
MULT = LogStructure(179, "MULT", "Qbd", "TimeUS,Id,Mult", "s--", "F--")
PARM = LogStructure(32, "PARM", "QNff", "TimeUS,Name,Value,Default", "s---", "F---")
MSG = LogStructure(35, "MSG", "QZ", "TimeUS,Message", "s-", "F-")
MODE = LogStructure(75, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn", "s---", "F---")
EV = LogStructure(139, "EV", "QB", "TimeUS,Id", "s-", "F-")
ERR = LogStructure(142, "ERR", "QBB", "TimeUS,Subsys,ECode", "s--", "F--")
ATT = LogStructure(60, "ATT", "QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF",
                   "sddddhh-", "F000000-")
RATE = LogStructure(61, "RATE", "Qffffffffffff",
                    "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut",
                    "skk-kk-kk-oo-", "F00-00-00-BB-")
IMU = LogStructure(131, "IMU", "QBffffffIIfBBHH",
                   "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
                   "s#EEEooo--O--zz", "F-000000-----00")
BARO = LogStructure(40, "BARO", "QBffcfIffB",
                    "TimeUS,I,Alt,Press,Temp,CRt,SMS,Offset,GndTemp,Health",
                    "s#mPOnsmO-", "F-00B0C?0-")
GPS = LogStructure(55, "GPS", "QBBIHBcLLeffffB",
                   "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
                   "s#-s-S-DUmnhnh-", "F--C-0BGGB000--")
MAG = LogStructure(65, "MAG", "QBhhhhhhhhhBI",
                   "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S",
                   "s#GGGGGGGGG-s", "F-CCCCCCCCC-F")
BAT = LogStructure(53, "BAT", "QBfffffcf",
                   "TimeUS,Instance,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res",
                   "s#vvAiJOw", "F-000!/?0")
POWR = LogStructure(41, "POWR", "QffHHB", "TimeUS,Vcc,VServo,Flags,AccFlags,Safety",
                    "svv---", "F00---")
CTUN = LogStructure(2, "CTUN", "Qffffffefffhh",
                    "TimeUS,ThI,ABst,ThO,ThH,DAlt,Alt,BAlt,DSAlt,SAlt,TAlt,DCRt,CRt",
                    "s----mmmmmmnn", "F----00B000BB")
PSCN = _psc(145, "N")
PSCE = _psc(146, "E")
PSCD = _psc(147, "D")
PIDR = _pid(57, "PIDR")
PIDP = _pid(58, "PIDP")
PIDY = _pid(59, "PIDY")
PIDA = _pid(62, "PIDA")
RCIN = LogStructure(36, "RCIN", "Q" + "H" * 14, _RC_LABELS, "s" + "Y" * 14, "F" + "-" * 14)
RCOU = LogStructure(38, "RCOU", "Q" + "H" * 14, _RC_LABELS, "s" + "Y" * 14, "F" + "-" * 14)
CMD = LogStructure(45, "CMD", "QHHHffffLLfB",
                   "TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame",
                   "s-------DUm-", "F-------GG0-")
XKF1 = LogStructure(90, "XKF1", "QBccCfffffffccce",
                    "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
                    "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB")

XKF3 = LogStructure(91, "XKF3", "QBcccccchhhcc",
                    "TimeUS,C,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT",
                    "s#nnnmmmGGG??", "F-BBBBBBCCCBB")
AHR2 = LogStructure(46, "AHR2", "QccCfLLffff", "TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4",
                    "sddhmDU----", "FBBB0GG----")
ORGN = LogStructure(47, "ORGN", "QBLLe", "TimeUS,Type,Lat,Lng,Alt", "s#DUm", "F-GGB")
POS = LogStructure(48, "POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt",
                   "sDUmmm", "FGG000")
ARM = LogStructure(49, "ARM", "QBIBB", "TimeUS,ArmState,ArmChecks,Forced,Method", "s----",
                   "F----")
VIBE = LogStructure(50, "VIBE", "QBfffI", "TimeUS,IMU,VibeX,VibeY,VibeZ,Clip", "s#ooo-",
                    "F-000-")
PM = LogStructure(51, "PM", "QHHIIHHIIIIII",
                  "TimeUS,NLon,NLoop,MaxT,Mem,Load,ErrL,IntE,ErrC,SPIC,I2CC,I2CI,Ex",
                  "s---b%------s", "F---0A------F")
MOTB = LogStructure(52, "MOTB", "QffffB", "TimeUS,LiftMax,BatVolt,ThLimit,ThrAvMx,FailFlags",
                    "s-----", "F-----")

STRUCTURES: tuple[LogStructure, ...] = (
    FMT, UNIT, FMTU, MULT, PARM, MSG, MODE, EV, ERR, ATT, RATE, IMU, BARO, GPS, MAG, BAT,
    POWR, CTUN, PSCN, PSCE, PSCD, PIDR, PIDP, PIDY, PIDA, RCIN, RCOU, CMD, XKF1, XKF3, AHR2,
    ORGN, POS, ARM, VIBE, PM, MOTB,
)
"""Every message type of the log, FMT first (the order of the FMT records in a file)."""


def _text(value: str) -> bytes:
    return value.encode("ascii", errors="replace")


def header_messages(t_us: int) -> bytes:
    """The start of every file: FMT of every type, then UNIT, MULT and FMTU records."""
    out = bytearray()
    for s in STRUCTURES:
        out += FMT.encode(s.msg_type, s.length, _text(s.name), _text(s.format),
                          _text(s.labels))
    for char, label in UNITS:
        out += UNIT.encode(t_us, ord(char), _text(label))
    for char, mult in MULTIPLIERS:
        out += MULT.encode(t_us, ord(char), mult)
    for s in STRUCTURES:
        if s is not FMT:
            out += FMTU.encode(t_us, s.msg_type, _text(s.units), _text(s.multipliers))
    return bytes(out)


def text_field(value: str) -> bytes:
    """A string field (n, N, Z) as bytes; struct pads or cuts it to the field's length."""
    return _text(value)
