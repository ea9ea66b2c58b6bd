"""bacpypes3 as the client of vavswarm's emulated zone (its documented object list).

Usage: bacnet_client.py LOCAL_PORT DEVICE_HOST:PORT. Prints one JSON object.
"""
import asyncio
import json
import sys

from bacpypes3.app import Application
from bacpypes3.argparse import SimpleArgumentParser
from bacpypes3.pdu import Address
from bacpypes3.primitivedata import Null, ObjectIdentifier, Real


def slots(array):
    """The priority array as 16 numbers or None."""
    out = []
    for pv in array:
        # A PriorityValue is a choice; the one set attribute is the value.
        v = None
        for name in ("real", "double", "unsigned", "integer", "enumerated", "boolean"):
            if getattr(pv, name, None) is not None:
                v = float(getattr(pv, name))
        out.append(v)
    return out


async def main():
    parser = SimpleArgumentParser()
    parser.add_argument("device")
    args = parser.parse_args()
    app = Application.from_args(args)
    dev = Address(args.device)

    async def read(obj, prop, index=None):
        return await asyncio.wait_for(
            app.read_property(dev, ObjectIdentifier(obj), prop, index), 5
        )

    async def write(obj, value, priority):
        await asyncio.wait_for(
            app.write_property(dev, ObjectIdentifier(obj), "present-value", value, priority=priority), 5
        )

    out = {}
    out["temperature"] = float(await read("analog-input,1", "present-value"))
    out["humidity"] = float(await read("analog-input,2", "present-value"))
    out["power"] = float(await read("analog-input,3", "present-value"))
    out["units"] = str(await read("analog-input,1", "units"))
    out["object_list"] = [str(o) for o in await read("device,1001", "object-list")]
    out["name"] = str(await read("analog-value,1", "object-name"))
    out["relinquish_default"] = float(await read("analog-value,1", "relinquish-default"))
    await write("analog-value,1", Real(21.5), 9)
    out["heating_written"] = float(await read("analog-value,1", "present-value"))
    out["slots_written"] = slots(await read("analog-value,1", "priority-array"))
    out["slot_9"] = str(await read("analog-value,1", "priority-array", 9))
    await write("analog-value,2", Real(24.5), 9)
    await write("binary-value,1", "active", None)
    out["heartbeat"] = str(await read("binary-value,1", "present-value"))
    await write("analog-value,1", Null(()), 9)
    out["slots_released"] = slots(await read("analog-value,1", "priority-array"))
    out["heating_released"] = float(await read("analog-value,1", "present-value"))
    try:
        await write("analog-input,1", Real(30.0), None)
        out["input_write"] = "accepted"
    # bacpypes3 raises the device's Error PDU as an exception outside the Exception tree.
    except BaseException as e:  # noqa: BLE001 - the error's class is what we report
        out["input_write"] = type(e).__name__ + ": " + str(e)
    app.close()
    print(json.dumps(out))


asyncio.run(main())
