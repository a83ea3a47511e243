# carebridge on Kubernetes: every role as a Deployment behind a Service, the migrate Job, the
# Ingress, and the policies. Postgres is outside (its URL is in the Secret `carebridge-database`,
# made by you, never committed: see deploy/README.md). Overlays set the namespace, the image and
# the sizes.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: carebridge
    includeSelectors: false
resources:
  - settings.yaml
  - migrate.yaml
  - recognizer.yaml
  - portal.yaml
  - relay.yaml
  - gateway.yaml
  - ingress.yaml
  - network-policies.yaml
images:
  - name: carebridge
    newName: ghcr.io/carebridge/carebridge
    newTag: latest
