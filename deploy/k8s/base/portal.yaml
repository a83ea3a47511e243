# The portal: caregivers' REST API, live alert streams and the dashboard.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: carebridge-portal
  labels:
    app.kubernetes.io/name: carebridge-portal
spec:
  replicas: 2
  revisionHistoryLimit: 5
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: carebridge-portal
  template:
    metadata:
      labels:
        app.kubernetes.io/name: carebridge-portal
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
        - name: portal
          image: carebridge
          args: ["serve", "--role", "portal"]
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
              memory: 512Mi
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
  name: carebridge-portal
  labels:
    app.kubernetes.io/name: carebridge-portal
spec:
  selector:
    app.kubernetes.io/name: carebridge-portal
  ports:
    - name: http
      port: 8080
      targetPort: http
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: carebridge-portal
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: carebridge-portal
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: carebridge-portal
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: carebridge-portal
  minReplicas: 2
  maxReplicas: 6
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      # robots reconnect (and resume) when a recognizer goes: scale down slowly
      stabilizationWindowSeconds: 600
      policies:
        - type: Pods
          value: 1
          periodSeconds: 300
