"""An unmodified roslibpy 2.x robot: advertises and publishes carebridge/Skeleton messages on
/carebridge/skeleton (and any other topic a message names) and subscribes to
/carebridge/results. Prints each result's JSON on a line.

Usage: roslibpy_client.py PORT TOKEN MESSAGES_JSON_FILE [WAIT_FOR]

Each item of the file is either a carebridge/Skeleton message (published 1/60 s apart), or
{"topic", "type", "msg", "at"}: a message for that topic, published `at` seconds after the
start (as a robot publishes in real time). After the last one the client waits up to 10 s for a
result containing WAIT_FOR (default: an activity answer, `"type":"activity"`; the welcome
names the activity model, so `"activity"` alone would match it)."""
import json
import sys
import time

import roslibpy

port, token, frames_file = int(sys.argv[1]), sys.argv[2], sys.argv[3]
wait_for = sys.argv[4] if len(sys.argv) > 4 else '"type":"activity"'
items = json.load(open(frames_file))
# With no port, roslibpy takes the host as the whole URL: the stream endpoint, token in a header.
ros = roslibpy.Ros(host="ws://127.0.0.1:%d/v1/stream" % port, headers={"Authorization": "Bearer " + token})
ros.run(timeout=10)
results = []
listener = roslibpy.Topic(ros, "/carebridge/results", "carebridge/Result")
listener.subscribe(lambda msg: results.append(msg["data"]))
topics = {"/carebridge/skeleton": roslibpy.Topic(ros, "/carebridge/skeleton", "carebridge/Skeleton")}
for item in items:
    if "topic" in item and item["topic"] not in topics:
        topics[item["topic"]] = roslibpy.Topic(ros, item["topic"], item["type"])
for t in topics.values():
    t.advertise()
time.sleep(0.5)
start = time.time()
for item in items:
    if "topic" in item:
        delay = start + item["at"] - time.time()
        if delay > 0:
            time.sleep(delay)
        topics[item["topic"]].publish(roslibpy.Message(item["msg"]))
    else:
        topics["/carebridge/skeleton"].publish(roslibpy.Message(item))
        time.sleep(1.0 / 60)
deadline = time.time() + 10
while time.time() < deadline and not any(wait_for in r for r in results):
    time.sleep(0.1)
for r in results:
    print(r, flush=True)
for t in topics.values():
    t.unadvertise()
listener.unsubscribe()
ros.close()
