"""pymodbus writing the emulated zone as integrators do: both 16-bit set points in one FC16
request, then releasing the float set points with NaNs other than 0x7FC00000 (the one 0.0/0.0
gives in C on x86, 0xFFC00000, and a signalling NaN).

Usage: modbus_integrator.py HOST PORT. Prints one JSON object with what it read.
"""
import json
import sys

from pymodbus.client import ModbusTcpClient

host, port = sys.argv[1], int(sys.argv[2])
c = ModbusTcpClient(host, port=port, timeout=2)
if not c.connect():
    sys.exit(f"cannot connect to {host}:{port}")
out = {}


def ok(r, what):
    if r.isError():
        sys.exit(f"{what}: {r}")
    return r


INT16 = c.DATATYPE.INT16
F32 = c.DATATYPE.FLOAT32
ok(c.write_registers(0, [2100, 2400], device_id=1), "FC16 holding 0-1")
r = ok(c.read_holding_registers(0, count=2, device_id=1), "read holding 0-1")
out["heating_pair"] = c.convert_from_registers(r.registers[0:1], INT16) * 0.01
out["cooling_pair"] = c.convert_from_registers(r.registers[1:2], INT16) * 0.01
# Half a point: refused with exception 2.
out["half_point_refused"] = c.write_registers(101, [0x41A0], device_id=1).isError()
ok(c.write_registers(100, [0xFFC0, 0x0000], device_id=1), "NaN 0xFFC00000 to holding 100-101")
ok(c.write_registers(102, [0x7F80, 0x0001], device_id=1), "signalling NaN to holding 102-103")
r = ok(c.read_holding_registers(100, count=4, device_id=1), "read holding 100-103")
out["heating_released"] = c.convert_from_registers(r.registers[0:2], F32)
out["cooling_released"] = c.convert_from_registers(r.registers[2:4], F32)
c.close()
print(json.dumps(out))
