"""pymodbus as the client of vavswarm's emulated zone (its documented register layout).

Usage: modbus_client.py HOST PORT. Prints one JSON object with what it read and wrote.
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


F32 = c.DATATYPE.FLOAT32
INT16 = c.DATATYPE.INT16
r = ok(c.read_input_registers(100, count=6, device_id=1), "read input 100-105")
out["temperature_f32"] = c.convert_from_registers(r.registers[0:2], F32)
out["humidity_f32"] = c.convert_from_registers(r.registers[2:4], F32)
out["power_f32"] = c.convert_from_registers(r.registers[4:6], F32)
r = ok(c.read_input_registers(0, count=1, device_id=1), "read input 0")
out["temperature_i16"] = c.convert_from_registers(r.registers, INT16) * 0.01
r = ok(c.read_holding_registers(0, count=2, device_id=1), "read holding 0-1")
out["heating_before"] = c.convert_from_registers(r.registers[0:1], INT16) * 0.01
out["cooling_before"] = c.convert_from_registers(r.registers[1:2], INT16) * 0.01
ok(c.write_register(0, 2150, device_id=1), "write holding 0")
r = ok(c.read_holding_registers(0, count=1, device_id=1), "read holding 0")
out["heating_written"] = c.convert_from_registers(r.registers, INT16) * 0.01
ok(c.write_registers(102, c.convert_to_registers(24.5, F32), device_id=1), "write holding 102-103")
r = ok(c.read_holding_registers(102, count=2, device_id=1), "read holding 102-103")
out["cooling_written"] = c.convert_from_registers(r.registers, F32)
ok(c.write_coil(0, True, device_id=1), "write coil 0")
out["heartbeat"] = ok(c.read_coils(0, count=1, device_id=1), "read coil 0").bits[0]
# Release the heating set point (0x8000); the cooling one stays, for the test to see.
ok(c.write_register(0, 0x8000, device_id=1), "release holding 0")
r = ok(c.read_holding_registers(0, count=1, device_id=1), "read holding 0")
out["heating_released"] = c.convert_from_registers(r.registers, INT16) * 0.01
r = c.read_input_registers(50, count=1, device_id=1)
out["unmapped_is_exception"] = r.isError()
c.close()
print(json.dumps(out))
