# The cluster's Zenoh router: every service connects to it as a client (tcp/imocap-router:7447); sites' routers
# and dashboards outside reach it over mutual TLS (imocap-router-tls, port 7448). One replica: a second router
# would need a router-to-router mesh of its own (deploy/README.md).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: imocap-router
  namespace: imocap
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
  template:
    metadata:
      labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 20, fsGroup: 20}
      containers:
        - name: router
          image: imocap:latest
          imagePullPolicy: IfNotPresent
          args: ["router", "--config", "/etc/imocap/router/router.json5", "--instance", "cloud"]
          ports:
            - {name: zenoh, containerPort: 7447, protocol: TCP}
            - {name: zenoh-tls, containerPort: 7448, protocol: TCP}
          readinessProbe:
            exec: {command: ["imocap", "health", "router", "--router", "tcp/127.0.0.1:7447"]}
            initialDelaySeconds: 3
            periodSeconds: 10
            timeoutSeconds: 8
          livenessProbe:
            exec: {command: ["imocap", "health", "router", "--router", "tcp/127.0.0.1:7447"]}
            initialDelaySeconds: 10
            periodSeconds: 20
            timeoutSeconds: 8
            failureThreshold: 3
          resources:
            requests: {cpu: 250m, memory: 128Mi}
            limits: {memory: 512Mi}
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: router-config, mountPath: /etc/imocap/router, readOnly: true}
            - {name: router-tls, mountPath: /etc/imocap/tls, readOnly: true}
            - {name: ca, mountPath: /etc/imocap/ca, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: router-config
          configMap: {name: imocap-router}
        - name: router-tls
          secret: {secretName: imocap-cloud-router}   # router.pem, router.key (imocap certs issue --site cloud)
        - name: ca
          secret: {secretName: imocap-ca}             # ca.pem
        - name: tmp
          emptyDir: {}
---
# Inside the cluster: plain TCP, reachable only from imocap pods (99-network-policy.yaml).
apiVersion: v1
kind: Service
metadata:
  name: imocap-router
  namespace: imocap
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
  ports:
    - {name: zenoh, port: 7447, targetPort: zenoh, protocol: TCP}
---
# Outside: mutual TLS only (a certificate from the imocap CA is required; access control per site: docs/security.md).
apiVersion: v1
kind: Service
metadata:
  name: imocap-router-tls
  namespace: imocap
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
spec:
  type: LoadBalancer
  selector: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: imocap}
  ports:
    - {name: zenoh-tls, port: 7448, targetPort: zenoh-tls, protocol: TCP}
