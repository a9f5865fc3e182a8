# The router's plain-TCP port only for imocap's own pods; the mutual-TLS port for anyone (the certificate is
# the admission). Services accept no connections at all (they are clients of the router).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: imocap-router
  namespace: imocap
  labels: {app.kubernetes.io/part-of: imocap}
spec:
  podSelector:
    matchLabels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchLabels: {app.kubernetes.io/part-of: imocap}
      ports:
        - {port: 7447, protocol: TCP}
    - ports:
        - {port: 7448, protocol: TCP}
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: imocap-services
  namespace: imocap
  labels: {app.kubernetes.io/part-of: imocap}
spec:
  podSelector:
    matchExpressions:
      - {key: app.kubernetes.io/name, operator: In, values: [fusion, anatomy, pose, store]}
  policyTypes: [Ingress]
  ingress: []
