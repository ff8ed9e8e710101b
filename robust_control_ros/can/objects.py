"""CANopen object indices, COB-IDs and the process-data layout shared by the master and the simulated drive.

Sources: CiA 301 (communication profile: NMT, SYNC, EMCY, heartbeat, PDO communication and mapping
parameters, the pre-defined connection set) and CiA 402-2 (drive profile: controlword, statusword, modes of
operation, the cyclic synchronous modes CSP/CSV/CST).  The layout below is this project's choice, not a
standard one: it is what :mod:`robust_control_ros.can.cia402` maps at configure time.

PDO layout per drive (transmission type 1: RPDO applied at the next SYNC, TPDO sent at every SYNC):

=========  =======================================================  ====================
PDO        mapped objects                                           length
=========  =======================================================  ====================
RPDO1      controlword 0x6040 (u16), target of the mode (see below)  4 (CST) or 6 bytes
TPDO1      statusword 0x6041 (u16), position actual 0x6064 (i32),   8 bytes
           torque actual 0x6077 (i16)
TPDO2      velocity actual 0x606C (i32)                              4 bytes
=========  =======================================================  ====================

The mode of operation 0x6060 is written once by SDO at configure time and read back from 0x6061, not
streamed: at 1 Mbit/s three drives at 1 kHz already load the bus to ~85 % (see :func:`frame_bits`), and every
byte counts.
"""

__all__ = ['DEVICE_TYPE', 'ERROR_REGISTER', 'PREDEFINED_ERROR_FIELD', 'COB_ID_SYNC', 'COMMUNICATION_CYCLE_PERIOD',
           'COB_ID_EMCY', 'PRODUCER_HEARTBEAT_TIME', 'IDENTITY', 'RPDO_COMMUNICATION', 'RPDO_MAPPING',
           'TPDO_COMMUNICATION', 'TPDO_MAPPING', 'ERROR_CODE', 'CONTROLWORD', 'STATUSWORD', 'QUICK_STOP_OPTION_CODE',
           'MODES_OF_OPERATION', 'MODES_OF_OPERATION_DISPLAY', 'POSITION_ACTUAL', 'VELOCITY_ACTUAL', 'TARGET_TORQUE',
           'MAX_TORQUE', 'MOTOR_RATED_TORQUE', 'TORQUE_ACTUAL', 'TARGET_POSITION', 'SOFTWARE_POSITION_LIMIT',
           'MAX_MOTOR_SPEED', 'TARGET_VELOCITY', 'SUPPORTED_DRIVE_MODES', 'PROFILE_402', 'NMT_COB_ID', 'SYNC_COB_ID',
           'EMCY_BASE', 'TPDO1_BASE', 'RPDO1_BASE', 'TPDO2_BASE', 'SDO_TX_BASE', 'SDO_RX_BASE', 'HEARTBEAT_BASE',
           'NMT_START', 'NMT_STOP', 'NMT_ENTER_PRE_OPERATIONAL', 'NMT_STATE_NAMES', 'NMT_OPERATIONAL', 'PDO_INVALID',
           'SYNCHRONOUS_EVERY_SYNC', 'MODES', 'RPDO1_HEAD', 'TPDO1_LAYOUT', 'TPDO2_LAYOUT', 'rpdo1_layout', 'pdo_bytes',
           'frame_bits', 'mapping_entry']

# ------------------------------------------------------------------ CiA 301 communication objects
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
PREDEFINED_ERROR_FIELD = 0x1003
COB_ID_SYNC = 0x1005
COMMUNICATION_CYCLE_PERIOD = 0x1006
COB_ID_EMCY = 0x1014
PRODUCER_HEARTBEAT_TIME = 0x1017
IDENTITY = 0x1018
RPDO_COMMUNICATION = 0x1400
RPDO_MAPPING = 0x1600
TPDO_COMMUNICATION = 0x1800
TPDO_MAPPING = 0x1A00

# ------------------------------------------------------------------ CiA 402 drive objects
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION_CODE = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
VELOCITY_ACTUAL = 0x606C
TARGET_TORQUE = 0x6071
MAX_TORQUE = 0x6072
MOTOR_RATED_TORQUE = 0x6076
TORQUE_ACTUAL = 0x6077
TARGET_POSITION = 0x607A
SOFTWARE_POSITION_LIMIT = 0x607D
MAX_MOTOR_SPEED = 0x6080
TARGET_VELOCITY = 0x60FF
SUPPORTED_DRIVE_MODES = 0x6502

#: Device type 0x1000 of a CiA 402 drive: profile number 402 in the low 16 bits.
PROFILE_402 = 402

# ------------------------------------------------------------------ function codes (pre-defined connection set)
NMT_COB_ID = 0x000
SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
RPDO1_BASE = 0x200
TPDO2_BASE = 0x280
SDO_TX_BASE = 0x580
SDO_RX_BASE = 0x600
HEARTBEAT_BASE = 0x700

#: NMT command specifiers (CiA 301 §7.2.8.3.1).
NMT_START = 0x01
NMT_STOP = 0x02
NMT_ENTER_PRE_OPERATIONAL = 0x80

#: NMT states as a heartbeat reports them (CiA 301 §7.2.8.3.2.1).
NMT_STATE_NAMES = {0x00: 'BOOT-UP', 0x04: 'STOPPED', 0x05: 'OPERATIONAL', 0x7F: 'PRE-OPERATIONAL'}
NMT_OPERATIONAL = 0x05

#: PDO COB-ID bit 31: the PDO does not exist / is not valid.
PDO_INVALID = 1 << 31
#: PDO transmission type 1: synchronous, every SYNC.
SYNCHRONOUS_EVERY_SYNC = 1

# ------------------------------------------------------------------ modes (0x6060) and their targets
#: Mode name of the configuration -> (0x6060 value, target object index, target bit length, supported-modes bit).
MODES = {
    'csp': (8, TARGET_POSITION, 32, 1 << 7),
    'csv': (9, TARGET_VELOCITY, 32, 1 << 8),
    'cst': (10, TARGET_TORQUE, 16, 1 << 9),
}

#: (index, subindex, bits) mapped into RPDO1 ahead of the mode's target.
RPDO1_HEAD = ((CONTROLWORD, 0, 16),)
#: TPDO1 and TPDO2 of every drive: (index, subindex, bits).
TPDO1_LAYOUT = ((STATUSWORD, 0, 16), (POSITION_ACTUAL, 0, 32), (TORQUE_ACTUAL, 0, 16))
TPDO2_LAYOUT = ((VELOCITY_ACTUAL, 0, 32),)


def rpdo1_layout(mode):
    """Mapped objects of RPDO1 for the drive mode ``mode`` ('csp', 'csv', 'cst')."""
    _, target, bits, _ = MODES[mode]
    return RPDO1_HEAD + ((target, 0, bits),)


def pdo_bytes(layout):
    """Data length (bytes) of a PDO with the mapped objects ``layout``."""
    return sum(bits for _, _, bits in layout) // 8


def frame_bits(n_bytes, worst_case_stuffing=False):
    """Bits on the wire of one classical CAN frame with an 11-bit identifier and ``n_bytes`` of data.

    47 bits of frame (SOF, identifier, control, CRC, ACK, EOF, intermission) plus 8 per data byte
    (ISO 11898-1); stuff bits are added after every five equal bits of the 34 + 8 n stuffed bits, at most
    ⌊(34 + 8 n − 1)/4⌋.
    """
    bits = 47 + 8 * n_bytes
    if worst_case_stuffing:
        bits += (34 + 8 * n_bytes - 1) // 4
    return bits


def mapping_entry(index, subindex, bits):
    """The 32-bit value of a PDO mapping entry (CiA 301 §7.4.8.3): index << 16 | subindex << 8 | bit length."""
    return (index << 16) | (subindex << 8) | bits
