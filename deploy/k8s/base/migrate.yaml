# The schema migration, run to completion before a rollout (deploy/README.md, "Upgrade"): a
# role never serves on a schema that is not current; it waits up to database_wait_s for this Job
# (and is not ready meanwhile), then exits and is restarted.
apiVersion: batch/v1
kind: Job
metadata:
  name: carebridge-migrate
  labels:
    app.kubernetes.io/name: carebridge-migrate
spec:
  backoffLimit: 6
  ttlSecondsAfterFinished: 3600
  template:
    metadata:
      labels:
        app.kubernetes.io/name: carebridge-migrate
        carebridge/database-client: "true"
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: migrate
          image: carebridge
          args: ["migrate"]
          envFrom:
            - configMapRef:
                name: carebridge-settings
          env:
            - name: CAREBRIDGE_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: carebridge-database
                  key: url
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              cpu: "1"
              memory: 256Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
