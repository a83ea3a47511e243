"""An unmodified roslibpy 2.x robot: advertises and publishes carebridge/Skeleton messages on
/carebridge/skeleton and subscribes to /carebridge/results. Prints each result's JSON on a line.
Usage: roslibpy_client.py PORT TOKEN FRAMES_JSON_FILE"""
import json
import sys
import time

import roslibpy

port, token, frames_file = int(sys.argv[1]), sys.argv[2], sys.argv[3]
frames = json.load(open(frames_file))
# With no port, roslibpy takes the host as the whole URL: the stream endpoint, token in a header.
ros = roslibpy.Ros(host="ws://127.0.0.1:%d/v1/stream" % port, headers={"Authorization": "Bearer " + token})
ros.run(timeout=10)
results = []
listener = roslibpy.Topic(ros, "/carebridge/results", "carebridge/Result")
listener.subscribe(lambda msg: results.append(msg["data"]))
talker = roslibpy.Topic(ros, "/carebridge/skeleton", "carebridge/Skeleton")
talker.advertise()
time.sleep(0.5)
for f in frames:
    talker.publish(roslibpy.Message(f))
    time.sleep(1.0 / 60)
deadline = time.time() + 10
while time.time() < deadline and not any('"activity"' in r for r in results):
    time.sleep(0.1)
for r in results:
    print(r, flush=True)
talker.unadvertise()
listener.unsubscribe()
ros.close()
