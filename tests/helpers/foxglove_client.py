"""Test helper: a Foxglove WebSocket client (tornado's), as the Foxglove app would connect.

    foxglove_client.py PORT SECONDS [--connect-timeout S]

Connects to ws://127.0.0.1:PORT (subprotocol foxglove.sdk.v1; retries until the server is up),
subscribes to every channel it advertises, counts the messages of each topic for SECONDS, then
prints one JSON line: the channels as advertised (topic: encoding, schema name, schema
encoding, schema), the count per topic, the first message of each topic (hex) and the span of
the log times per topic (first, last; ns).
"""

import asyncio
import json
import socket
import struct
import sys

from tornado.httpclient import HTTPRequest
from tornado.websocket import websocket_connect

SUBPROTOCOL = 'foxglove.sdk.v1'


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nobody listens on now (for a server this test starts)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


async def connect(port: int, timeout: float):
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while True:
        try:
            return await websocket_connect(HTTPRequest(f'ws://127.0.0.1:{port}/'),
                                           subprotocols=[SUBPROTOCOL])
        except (ConnectionError, OSError):
            if loop.time() > end:
                raise
            await asyncio.sleep(0.2)


async def main(port: int, seconds: float, connect_timeout: float) -> dict:
    ws = await connect(port, connect_timeout)
    loop = asyncio.get_running_loop()
    channels, subs, counts, first, largest, span = {}, {}, {}, {}, {}, {}
    capabilities, times = [], []
    end = loop.time() + seconds
    while loop.time() < end:
        try:
            msg = await asyncio.wait_for(ws.read_message(), timeout=max(0.05, end - loop.time()))
        except asyncio.TimeoutError:
            break
        if msg is None:   # the server went away
            break
        if isinstance(msg, str):
            op = json.loads(msg)
            if op.get('op') == 'serverInfo':
                capabilities = op.get('capabilities', [])
            if op.get('op') == 'advertise':
                new = []
                for ch in op['channels']:
                    channels[ch['id']] = ch
                    sid = len(subs)
                    subs[sid] = ch['topic']
                    new.append({'id': sid, 'channelId': ch['id']})
                ws.write_message(json.dumps({'op': 'subscribe', 'subscriptions': new}))
            continue
        if msg[0] == 2:   # the server's time: opcode, ns
            times.append(struct.unpack_from('<Q', msg, 1)[0])
        if msg[0] == 1:   # message data: opcode, subscription id, log time, payload
            sid, log_ns = struct.unpack_from('<IQ', msg, 1)
            topic = subs[sid]
            counts[topic] = counts.get(topic, 0) + 1
            first.setdefault(topic, msg[13:].hex())
            if len(msg) - 13 > len(largest.get(topic, '')) // 2:
                largest[topic] = msg[13:].hex()
            span[topic] = [span.get(topic, [log_ns])[0], log_ns]
    ws.close()
    return {'channels': {c['topic']: [c['encoding'], c['schemaName'], c.get('schemaEncoding'),
                                      c['schema']] for c in channels.values()},
            'counts': counts, 'first': first, 'largest': largest, 'span': span,
            'capabilities': capabilities, 'times': times}


if __name__ == '__main__':
    port, seconds = int(sys.argv[1]), float(sys.argv[2])
    timeout = float(sys.argv[sys.argv.index('--connect-timeout') + 1]) \
        if '--connect-timeout' in sys.argv else 30.0
    print(json.dumps(asyncio.run(main(port, seconds, timeout))), flush=True)
