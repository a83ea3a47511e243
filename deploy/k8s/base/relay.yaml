# The teleoperation relay: caregivers' browsers to robots' tunnels. Replicas share the robots'
# leases through the store (teleop_leases), so two never both grant one (overlays scale it).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: carebridge-relay
  labels:
    app.kubernetes.io/name: carebridge-relay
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
      app.kubernetes.io/name: carebridge-relay
  template:
    metadata:
      labels:
        app.kubernetes.io/name: carebridge-relay
        carebridge/database-client: "true"
    spec:
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: relay
          image: carebridge
          args: ["serve", "--role", "relay"]
          ports:
            - name: http
              containerPort: 8080
          envFrom:
            - configMapRef:
                name: carebridge-settings
          env:
            - name: CAREBRIDGE_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: carebridge-database
                  key: url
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
              cpu: "250m"
              memory: 128Mi
            limits:
              cpu: "1"
              memory: 256Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
---
apiVersion: v1
kind: Service
metadata:
  name: carebridge-relay
  labels:
    app.kubernetes.io/name: carebridge-relay
spec:
  selector:
    app.kubernetes.io/name: carebridge-relay
  ports:
    - name: http
      port: 8080
      targetPort: http
