apiVersion: v1
kind: Namespace
metadata:
  name: carebridge
  labels:
    # the restricted Pod Security Standard: every pod runs as non-root, read-only, no capabilities
    pod-security.kubernetes.io/enforce: restricted
