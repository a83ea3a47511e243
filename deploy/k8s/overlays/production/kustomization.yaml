# Production: its own namespace, a pinned image, more recognizers. Before applying, make the two
# Secrets (never committed; deploy/README.md, "Kubernetes"):
#   kubectl -n carebridge create secret generic carebridge-database --from-literal=url=postgres://...
#   kubectl -n carebridge create secret generic carebridge-gateway-host-key --from-file=host_key
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: carebridge
resources:
  - namespace.yaml
  - ../../base
images:
  - name: ghcr.io/carebridge/carebridge
    newTag: "0.1.0"
replicas:
  - name: carebridge-recognizer
    count: 3
  - name: carebridge-portal
    count: 2
  - name: carebridge-relay
    count: 2
patches:
  - target:
      kind: HorizontalPodAutoscaler
      name: carebridge-recognizer
    patch: |-
      - op: replace
        path: /spec/minReplicas
        value: 3
      - op: replace
        path: /spec/maxReplicas
        value: 20
