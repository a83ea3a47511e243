# Who may talk to whom (the namespace is carebridge's alone). Nothing enters a pod unless a
# policy below lets it, and nothing leaves one but DNS, the database and the relay's dials to the
# gateways' tunnels:
#   - recognizer, portal, relay: HTTP from the ingress controller only;
#   - gateway: SSH from anywhere (robots); its tunnel ports from the relay only;
#   - the database (in-cluster Postgres, labelled carebridge/database: "true", e.g. by the
#     CloudNativePG cluster's inheritedMetadata): from the roles only. An external database's
#     own firewall must say the same (deploy/README.md); the egress rule here names its port.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-default-deny
spec:
  podSelector: {}
  policyTypes: [Ingress, Egress]
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-web-from-ingress
spec:
  podSelector:
    matchExpressions:
      - key: app.kubernetes.io/name
        operator: In
        values: [carebridge-recognizer, carebridge-portal, carebridge-relay]
  policyTypes: [Ingress]
  ingress:
    - from:
        - namespaceSelector:
            matchLabels:
              kubernetes.io/metadata.name: ingress-nginx
      ports:
        - port: 8080
          protocol: TCP
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-gateway-ssh-from-robots
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: carebridge-gateway
  policyTypes: [Ingress]
  ingress:
    - ports:
        - port: 2222
          protocol: TCP
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-tunnels-from-relay
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: carebridge-gateway
  policyTypes: [Ingress]
  ingress:
    # every port: the tunnels' ports are chosen when a robot connects
    - from:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: carebridge-relay
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-database-from-roles
spec:
  podSelector:
    matchLabels:
      carebridge/database: "true"
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              carebridge/database-client: "true"
      ports:
        - port: 5432
          protocol: TCP
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-egress
spec:
  podSelector:
    matchLabels:
      carebridge/database-client: "true"
  policyTypes: [Egress]
  egress:
    - ports:
        - port: 53
          protocol: UDP
        - port: 53
          protocol: TCP
    # the database (an overlay can narrow `to` to its address range)
    - ports:
        - port: 5432
          protocol: TCP
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: carebridge-relay-to-tunnels
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: carebridge-relay
  policyTypes: [Egress]
  egress:
    - to:
        - podSelector:
            matchLabels:
              app.kubernetes.io/name: carebridge-gateway
