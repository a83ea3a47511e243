# The SSH gateway: robots' reverse tunnels (`ssh -R`). Robots reach it on port 22 of a
# LoadBalancer; the tunnels it opens listen on the pod's own address, and only the relay may
# reach them (network-policies.yaml). Each pod records its tunnels under its own name and
# address (`gateway.ssh.instance`, `gateway.ssh.forward_host`), so the relay dials the pod that
# holds a robot's tunnel and several gateways can run side by side. The host key is a Secret
# (`ssh-keygen -t ed25519 -N '' -f host_key`; deploy/README.md), the same for every pod, so that
# robots' known_hosts hold across pods and restarts.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: carebridge-gateway
  labels:
    app.kubernetes.io/name: carebridge-gateway
spec:
  replicas: 1
  revisionHistoryLimit: 5
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: carebridge-gateway
  template:
    metadata:
      labels:
        app.kubernetes.io/name: carebridge-gateway
        carebridge/database-client: "true"
    spec:
      automountServiceAccountToken: false
      # robots' tunnels drop when a gateway pod stops; they reconnect to another
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: gateway
          image: carebridge
          args: ["serve", "--role", "gateway"]
          ports:
            - name: http
              containerPort: 8080
            - name: ssh
              containerPort: 2222
          envFrom:
            - configMapRef:
                name: carebridge-settings
          env:
            - name: CAREBRIDGE_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: carebridge-database
                  key: url
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            - name: POD_IP
              valueFrom:
                fieldRef:
                  fieldPath: status.podIP
            - name: CAREBRIDGE_GATEWAY__LISTEN
              value: "0.0.0.0:2222"
            - name: CAREBRIDGE_GATEWAY__HOST_KEY_PATH
              value: /etc/carebridge/host-key/host_key
            - name: CAREBRIDGE_GATEWAY__SSH__INSTANCE
              value: $(POD_NAME)
            - name: CAREBRIDGE_GATEWAY__SSH__FORWARD_BIND
              value: "0.0.0.0"
            - name: CAREBRIDGE_GATEWAY__SSH__FORWARD_HOST
              value: $(POD_IP)
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 10
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 250m
              memory: 128Mi
            limits:
              cpu: "1"
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: host-key
              mountPath: /etc/carebridge/host-key
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: host-key
          secret:
            secretName: carebridge-gateway-host-key
            defaultMode: 0440
            optional: false
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
---
# Robots dial this from their homes.
apiVersion: v1
kind: Service
metadata:
  name: carebridge-gateway-ssh
  labels:
    app.kubernetes.io/name: carebridge-gateway
spec:
  type: LoadBalancer
  # keep robots' source addresses (the gateway's per-source login lockout needs them)
  externalTrafficPolicy: Local
  selector:
    app.kubernetes.io/name: carebridge-gateway
  ports:
    - name: ssh
      port: 22
      targetPort: ssh
---
# Probes and metrics, inside the cluster.
apiVersion: v1
kind: Service
metadata:
  name: carebridge-gateway
  labels:
    app.kubernetes.io/name: carebridge-gateway
spec:
  selector:
    app.kubernetes.io/name: carebridge-gateway
  ports:
    - name: http
      port: 8080
      targetPort: http
