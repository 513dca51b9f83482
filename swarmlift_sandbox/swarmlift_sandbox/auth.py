"""Seal the per-tick traffic where the middleware has no DDS Security.

The Fast DDS wheel of PyPI is built without DDS Security. Every AgentState, AgentCommand and
Mission ends with a payload_msgs/Seal, whose ``mac`` is a keyed BLAKE2b-256 (RFC 7693;
hashlib, standard library) over the message's serialized CDR bytes before the mac (the
``run`` id included), under a key of the message's topic. Keyed BLAKE2 is a MAC by design
(no HMAC construction needed); it was chosen over HMAC-SHA256 for the tick path: a whole
seal costs less than the HMAC alone (scripts/bench_lockstep --auth-cost times both), and far
less code runs cold between two ticks.

- One secret per run (32 random bytes; the launcher makes one in the run folder, ``rosnet up``
  one for its network, an operator gives one on real machines), read from a file only its
  owner may read.
- Keys: one per topic, derived from the secret (BLAKE2b keyed with the secret, over the
  topic's name): a message sealed for
  /agent_3/state does not pass on /agent_4/state, nor a state as a command.
- Replays: a message carries the run's id (drawn by the sim at start, sent in the mission)
  and its tick; the receivers take only the current run, and only ticks that move forward
  (the sim: the current tick in lock-step).
- Holders of the secret are trusted (the sim and the agents of one run share it); an agent
  that is itself compromised is out of scope (per-agent keys would need the sim to hold them
  all, and signatures to stop an agent forging the sim: a later step).

Pure apart from rclpy's serialization (no node, no executor). The layout (the mac is the last
32 bytes of the CDR) is checked in tests/ros/test_auth.py for every sealed type.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import os
import pathlib
import secrets
import stat

from swarmlift.files import InputError, read_text

MAC_SIZE = 32
KEY_SIZE = 32


class AuthError(Exception):
    """A key file that cannot be used (missing, readable by others, wrong size)."""


def new_secret() -> bytes:
    """Return a new random secret of KEY_SIZE bytes."""
    return secrets.token_bytes(KEY_SIZE)


def new_run_id() -> int:
    """Return a new run id: random, never 0 (0 is an unsealed message's)."""
    return secrets.randbits(63) | 1


def write_secret(path: pathlib.Path, secret: bytes | None = None) -> pathlib.Path:
    """Write a secret (new unless given) as one line of hex, readable by its owner only."""
    secret = new_secret() if secret is None else secret
    path = pathlib.Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, secret.hex().encode() + b'\n')
    finally:
        os.close(fd)
    return path


def read_secret(path: str | os.PathLike) -> bytes:
    """Return the secret of a key file; raise AuthError naming the problem and the fix."""
    path = pathlib.Path(path)
    try:
        text = read_text(path, 'key file', limit=4096).strip()
        st = path.stat()
    except InputError as exc:
        raise AuthError(f'key file {exc}') from None
    except OSError as exc:
        raise AuthError(f'key file {path}: {exc.strerror}') from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise AuthError(f'key file {path} may be read by others (mode '
                        f'{stat.filemode(st.st_mode)}): chmod 600 {path}')
    if st.st_uid != os.getuid():
        raise AuthError(f'key file {path} belongs to uid {st.st_uid}, not to this user')
    try:
        secret = bytes.fromhex(text)
    except ValueError:
        raise AuthError(f'key file {path}: not one line of hex') from None
    if len(secret) < KEY_SIZE:
        raise AuthError(f'key file {path}: {len(secret)} bytes, at least {KEY_SIZE} needed '
                        f'(make one with: python -m swarmlift_sandbox.auth new FILE)')
    return secret


def _mac(key: bytes, body: bytes) -> bytes:
    return hashlib.blake2b(body, key=key, digest_size=MAC_SIZE).digest()


class Sealer:
    """Seals and checks the serialized messages of one run under one secret."""

    def __init__(self, secret: bytes) -> None:
        self._secret = secret
        self._keys: dict[str, bytes] = {}

    def key(self, topic: str) -> bytes:
        """Return the key of a topic, derived from the secret once."""
        k = self._keys.get(topic)
        if k is None:
            k = self._keys[topic] = hashlib.blake2b(
                b'swarmlift topic ' + topic.encode(), key=self._secret, digest_size=KEY_SIZE,
                person=b'swarmlift key').digest()
        return k

    def seal(self, topic: str, cdr: bytes) -> bytes:
        """Return the serialized message with its mac filled in (cdr ends with a zero mac)."""
        body = cdr[:-MAC_SIZE]
        return body + _mac(self.key(topic), body)

    def genuine(self, topic: str, cdr: bytes) -> bool:
        """Return whether the serialized message carries the mac of its topic's key."""
        if len(cdr) <= MAC_SIZE:
            return False
        body = cdr[:-MAC_SIZE]
        return hmac.compare_digest(_mac(self.key(topic), body), cdr[-MAC_SIZE:])


def sealer_from(path: str) -> Sealer | None:
    """Return the Sealer of a key file, or None for '' (authentication off)."""
    return Sealer(read_secret(path)) if path else None


def main(argv: list[str] | None = None) -> int:
    """Make a key file for authenticated traffic: ``python -m swarmlift_sandbox.auth new FILE``."""
    ap = argparse.ArgumentParser(prog='python -m swarmlift_sandbox.auth',
                                 description='make a key file for authenticated traffic')
    sub = ap.add_subparsers(dest='cmd', required=True)
    sub.add_parser('new', help='write a new secret (mode 600)').add_argument('file')
    args = ap.parse_args(argv)
    path = pathlib.Path(args.file)
    if path.exists():
        ap.error(f'{path} exists; not overwritten')
    write_secret(path)
    print(f'{path}: a new secret (mode 600); give the same file to the sim and every agent')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
