"""A minimal Foxglove WebSocket protocol client: what the view serves, without the app.

Speaks the Foxglove WebSocket protocol (https://github.com/foxglove/ws-protocol,
docs/spec.md), offered as ``foxglove.websocket.v1`` and as ``foxglove.sdk.v1``, the name the
Foxglove SDK's server (0.30) accepts, with the same messages: the server's JSON
``serverInfo`` and ``advertise`` (channels: id, topic, encoding, schema), the client's
``subscribe``, the server's binary message data (opcode 1, uint32 subscription id, uint64
log time [ns], payload; little endian). A thread runs the asyncio connection; the messages
are collected per topic as (log time [ns], payload bytes).

``python -m vss_ros.apps.view_client [ws://127.0.0.1:8765] [--seconds 5]`` prints each
channel and how many messages came on it.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import struct
import threading
import time

SUBPROTOCOLS = ('foxglove.websocket.v1', 'foxglove.sdk.v1')
MESSAGE_DATA = 0x01


class ViewClient:
    """Connect to ``url``, subscribe to every channel whose topic is in ``topics`` (all when
    None), collect what comes in ``messages[topic]``; ``close()`` ends it."""

    def __init__(self, url: str, topics=None) -> None:
        self.url, self.topics = url, None if topics is None else set(topics)
        self.channels: dict[str, dict] = {}          # topic -> the advertised channel
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self.server_info: dict = {}
        self.subprotocol = ''
        self.error: BaseException | None = None
        self._subs: dict[int, str] = {}               # subscription id -> topic
        self._loop = asyncio.new_event_loop()
        self._done = asyncio.Event()
        self._thread = threading.Thread(target=self._run, name='view-client', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._loop.run_until_complete(self._session())
        except BaseException as exc:  # noqa: BLE001 - reported to the caller
            self.error = exc

    async def _session(self) -> None:
        import websockets
        async with websockets.connect(self.url, subprotocols=list(SUBPROTOCOLS),
                                      max_size=None) as ws:
            self.subprotocol = ws.subprotocol
            reader = asyncio.ensure_future(self._read(ws))
            await self._done.wait()
            reader.cancel()

    async def _read(self, ws) -> None:
        async for frame in ws:
            if isinstance(frame, bytes):
                if frame[0] == MESSAGE_DATA:
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    topic = self._subs.get(sub)
                    if topic is not None:
                        self.messages.setdefault(topic, []).append((log_time, frame[13:]))
                continue
            msg = json.loads(frame)
            if msg.get('op') == 'serverInfo':
                self.server_info = msg
            elif msg.get('op') == 'advertise':
                subscribe = []
                for ch in msg['channels']:
                    self.channels[ch['topic']] = ch
                    if self.topics is None or ch['topic'] in self.topics:
                        sub = len(self._subs) + 1
                        self._subs[sub] = ch['topic']
                        subscribe.append({'id': sub, 'channelId': ch['id']})
                if subscribe:
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subscribe}))

    def wait(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and self.error is None:
            if cond():
                return True
            time.sleep(0.01)
        return bool(cond())

    def close(self) -> None:
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._done.set)
        self._thread.join(timeout=5.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='view_client', description=__doc__.split('\n')[0])
    ap.add_argument('url', nargs='?', default='ws://127.0.0.1:8765')
    ap.add_argument('--seconds', type=float, default=5.0)
    args = ap.parse_args(argv)
    client = ViewClient(args.url)
    time.sleep(args.seconds)
    client.close()
    if client.error is not None:
        print(f'view_client: error: cannot read {args.url}: {client.error}; is the view '
              'running (ros2 run vss_ros view)?')
        return 1
    for topic, ch in sorted(client.channels.items()):
        n = len(client.messages.get(topic, ()))
        print(f'{topic:28s} {ch.get("schemaName", ""):38s} {n / args.seconds:8.1f} msg/s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
