"""A bacpypes3 device with the objects of vavswarm's emulated zone, for vavswarm's client.

Usage: bacnet_device.py --address ADDR/8:PORT --instance N. Prints "ready" once serving;
stops when stdin closes.
"""
import asyncio
import sys

from bacpypes3.app import Application
from bacpypes3.argparse import SimpleArgumentParser
from bacpypes3.local.analog import AnalogInputObject, AnalogValueObjectCmd
from bacpypes3.local.binary import BinaryValueObject


def common(oid, name):
    return dict(
        objectIdentifier=oid,
        objectName=name,
        statusFlags=[0, 0, 0, 0],
        eventState="normal",
        outOfService=False,
    )


async def main():
    args = SimpleArgumentParser().parse_args()
    app = Application.from_args(args)
    for oid, name, value, units in [
        ("analog-input,1", "zone-temperature", 22.5, "degreesCelsius"),
        ("analog-input,2", "zone-humidity", 45.0, "percentRelativeHumidity"),
        ("analog-input,3", "hvac-power", 1200.0, "watts"),
    ]:
        app.add_object(AnalogInputObject(presentValue=value, units=units, **common(oid, name)))
    for oid, name, default in [
        ("analog-value,1", "heating-setpoint", 18.33),
        ("analog-value,2", "cooling-setpoint", 26.67),
    ]:
        app.add_object(
            AnalogValueObjectCmd(
                presentValue=default,
                relinquishDefault=default,
                units="degreesCelsius",
                **common(oid, name),
            )
        )
    app.add_object(BinaryValueObject(presentValue="inactive", **common("binary-value,1", "heartbeat")))
    # The sockets are opened by tasks of their own; "ready" only once they are bound (a private
    # attribute, as of bacpypes3 0.0.110: the version the tests pin).
    for link_layer in app.link_layers.values():
        await asyncio.gather(*link_layer.server._transport_tasks)
    print("ready", flush=True)
    await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    app.close()


asyncio.run(main())
