#!/usr/bin/env python3
"""terravol_client.py: a client of `terravol serve` using only Python's standard library.

Use it as a module (``Client``) or run it:

    python3 client/terravol_client.py --url http://127.0.0.1:8470 --demo

The demo makes a rough terrain and two wheels, asks for the volume metrics and wrenches of a
batch of wheel states, then opens a soil session, commits one step and queries again (the rut
changes the answer), and cleans up. It prints one JSON line with what it sent and got, so a
test can recompute the batch with the library and compare the numbers bit for bit: Python's
float repr and json both round-trip doubles exactly.
"""
import argparse
import http.client
import json
import math
import sys
import urllib.parse


class ServeError(Exception):
    """An error answer of the server: its HTTP status, the field at fault and the message."""

    def __init__(self, status, field, message):
        super().__init__(f"HTTP {status}: {message}")
        self.status, self.field, self.message = status, field, message


class Client:
    """One keep-alive connection to a terravol server."""

    def __init__(self, url, token=None, timeout=60.0):
        u = urllib.parse.urlparse(url)
        if u.scheme != "http" or not u.hostname:
            raise ValueError(f"url {url!r}: expected http://HOST:PORT")
        self.host, self.port, self.timeout = u.hostname, u.port or 80, timeout
        self.token = token
        self.conn = None

    def request(self, method, path, body=None):
        """Send one request; returns the decoded JSON answer or raises ServeError."""
        # allow_nan=False: JSON has no NaN or Infinity, and the server would refuse them
        data = None if body is None else json.dumps(body, allow_nan=False).encode()
        headers = {"Content-Type": "application/json"}
        if self.token:
            headers["Authorization"] = "Bearer " + self.token
        for attempt in (0, 1):
            if self.conn is None:
                self.conn = http.client.HTTPConnection(self.host, self.port, timeout=self.timeout)
            try:
                self.conn.request(method, path, body=data, headers=headers)
                resp = self.conn.getresponse()
                raw = resp.read()
                break
            except (ConnectionError, http.client.HTTPException):
                # a kept-alive connection the server closed: open a new one once
                self.conn.close()
                self.conn = None
                if attempt:
                    raise
        ctype = resp.getheader("Content-Type", "")
        answer = json.loads(raw) if ctype.startswith("application/json") and raw else raw
        if resp.status >= 400:
            err = answer.get("error", {}) if isinstance(answer, dict) else {}
            raise ServeError(resp.status, err.get("field"), err.get("message", raw))
        return answer

    def close(self):
        if self.conn:
            self.conn.close()
            self.conn = None

    # the API, one method per endpoint used here
    def health(self):
        return self.request("GET", "/v1/health")

    def create_terrain(self, **spec):
        return self.request("POST", "/v1/terrains", spec)

    def create_wheel(self, **spec):
        return self.request("POST", "/v1/wheels", spec)

    def contact(self, states, terrain=None, session=None, soil=None, force=None):
        body = {"states": states}
        if terrain is not None:
            body["terrain"] = terrain
        if session is not None:
            body["session"] = session
        if soil is not None:
            body["soil"] = soil
        if force is not None:
            body["force"] = force
        return self.request("POST", "/v1/contact", body)

    def open_session(self, terrain, soil=None):
        body = {"terrain": terrain}
        if soil is not None:
            body["soil"] = soil
        return self.request("POST", "/v1/sessions", body)

    def commit(self, session, states, dt):
        return self.request("POST", f"/v1/sessions/{session}/commit", {"dt": dt, "states": states})

    def delete(self, kind, ident):
        return self.request("DELETE", f"/v1/{kind}/{ident}")


def quat_from_euler(roll, pitch, yaw):
    """(w, x, y, z) of yaw about z, then pitch about y, then roll about x (as tv_pose_from_euler)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def demo(client):
    terrain_spec = {"id": "py-rough", "kind": "rough", "size": [1.2, 0.8], "cell": 0.005,
                    "rms": 0.004, "wavelength": 0.4, "octaves": 4, "persistence": 0.5, "seed": 11}
    wheels = {"py-cyl": {"id": "py-cyl", "kind": "cylinder", "radius": 0.125, "width": 0.16},
              "py-torus": {"id": "py-torus", "kind": "torus", "outer": 0.125, "tube": 0.05}}
    terrain = client.create_terrain(**terrain_spec)
    for spec in wheels.values():
        client.create_wheel(**spec)
    # three states; quaternions computed here and sent as they are
    states = [
        {"wheel": "py-cyl", "pose": {"pos": [0.1, 0.05, 0.11], "quat": quat_from_euler(0.0, 0.3, 0.1)},
         "vel": [0.2, 0.01, 0.0], "omega": [0.0, 1.9, 0.02]},
        {"wheel": "py-torus", "pose": {"pos": [-0.2, -0.1, 0.117], "quat": quat_from_euler(0.05, 1.0, -0.2)},
         "vel": [0.1, 0.0, -0.01], "omega": [0.0, 0.6, 0.0]},
        {"wheel": "py-cyl", "pose": {"pos": [0.3, -0.2, 0.112], "quat": [1.0, 0.0, 0.0, 0.0]},
         "vel": [0.0, 0.0, 0.0], "omega": [0.0, 0.0, 0.0]},
    ]
    force = {"model": "hypervolume"}
    request = {"terrain": "py-rough", "soil": "dry_sand", "force": force, "states": states}
    response = client.contact(states, terrain="py-rough", soil="dry_sand", force=force)
    # a soil session: one accepted step of the first state, then the same query sees the rut
    session = client.open_session("py-rough", soil="dry_sand")
    committed = client.commit(session["id"], states[:1], dt=0.01)
    after = client.contact(states[:1], session=session["id"], force=force)
    client.delete("sessions", session["id"])
    for ident in wheels:
        client.delete("wheels", ident)
    client.delete("terrains", "py-rough")
    print(json.dumps({"terrain_spec": terrain_spec, "terrain": terrain, "wheels": wheels,
                      "request": request, "response": response,
                      "session_step": committed["soil_step"],
                      "volume_before": response["results"][0]["volume"],
                      "volume_after_commit": after["results"][0]["volume"]}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", default="http://127.0.0.1:8470")
    ap.add_argument("--token-file", help="file holding the server's bearer token")
    ap.add_argument("--demo", action="store_true", help="run the demonstration (see above)")
    a = ap.parse_args()
    token = None
    if a.token_file:
        with open(a.token_file) as f:
            token = f.readline().strip()
    c = Client(a.url, token)
    try:
        if a.demo:
            demo(c)
        else:
            print(json.dumps(c.health()))
    except ServeError as e:
        print(f"terravol_client: {e} (field {e.field})", file=sys.stderr)
        return 1
    finally:
        c.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
