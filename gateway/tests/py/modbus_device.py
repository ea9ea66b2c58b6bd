"""A pymodbus TCP server laid out like vavswarm's emulated zone, for vavswarm's client.

Usage: modbus_device.py PORT. Prints "ready" once listening; stops when stdin closes.
"""
import asyncio
import sys

from pymodbus.server import ModbusTcpServer
from pymodbus.simulator import DataType, SimData, SimDevice


async def main():
    port = int(sys.argv[1])
    device = SimDevice(
        id=1,
        simdata=(
            # Coils: the heartbeat.
            [SimData(0, values=[False], datatype=DataType.BITS)],
            # Discrete inputs: none used.
            [SimData(0, values=[False], datatype=DataType.BITS)],
            # Holding registers: heating and cooling set points, 0.01 degC (65 and 80 degF).
            [SimData(0, values=[1833, 2667], datatype=DataType.INT16)],
            # Input registers: temperature, humidity, power as float32 from 100.
            [SimData(100, values=[22.5, 45.0, 1200.0], datatype=DataType.FLOAT32)],
        ),
    )
    server = ModbusTcpServer(device, address=("127.0.0.1", port))
    await server.serve_forever(background=True)
    print("ready", flush=True)
    await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    await server.shutdown()


asyncio.run(main())
