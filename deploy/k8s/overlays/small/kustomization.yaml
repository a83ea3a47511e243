# A small cluster (a few hundred robots): one of each role but two portals, smaller requests.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: carebridge
resources:
  - namespace.yaml
  - ../../base
replicas:
  - name: carebridge-recognizer
    count: 2
patches:
  - target:
      kind: Deployment
      name: carebridge-recognizer
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: 500m
