# One host for caregivers and robots, TLS at the ingress (ingress-nginx; the Secret
# `carebridge-tls` holds the certificate, from cert-manager or by hand). Robots' streams and
# caregivers' teleoperation and alert streams are long-lived WebSockets / SSE: the proxy's read
# and send timeouts are an hour (the services send pings well inside that), and buffering is off
# for the event stream.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: carebridge
  annotations:
    nginx.ingress.kubernetes.io/proxy-read-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-buffering: "off"
    nginx.ingress.kubernetes.io/proxy-body-size: 16m
spec:
  ingressClassName: nginx
  tls:
    - hosts: [carebridge.example.org]
      secretName: carebridge-tls
  rules:
    - host: carebridge.example.org
      http:
        paths:
          - path: /v1/stream
            pathType: Exact
            backend:
              service:
                name: carebridge-recognizer
                port:
                  name: http
          - path: /v1/teleop
            pathType: Prefix
            backend:
              service:
                name: carebridge-relay
                port:
                  name: http
          - path: /
            pathType: Prefix
            backend:
              service:
                name: carebridge-portal
                port:
                  name: http
