# Configuration as ConfigMaps (certificates are Secrets, made by hand: deploy/README.md, "Kubernetes").
#   imocap-config: one json5 file with every service's section (IMOCAP_CONFIG points at it); each service reads
#                  'bus' and its own section (services/*/config.py list the settings).
#   imocap-router: the router's file: plain TCP inside the cluster (7447, reachable only from imocap pods:
#                  99-network-policy.yaml) and mutual TLS for sites and dashboards outside (7448).
apiVersion: v1
kind: ConfigMap
metadata:
  name: imocap-config
  namespace: imocap
  labels:
    app.kubernetes.io/part-of: imocap
data:
  imocap.json5: |
    {
      bus: { connect: ["tcp/imocap-router:7447"] },
      fusion: { state_dir: "/var/lib/imocap/fusion", checkpoint_period_s: 1.0 },
      anatomy: { state_dir: "/var/lib/imocap/anatomy" },
      pose: { threads: 1 },
      store: { dir: "/var/lib/imocap/recordings", keys: ["mocap/**"], retention_days: 0 },
    }
---
apiVersion: v1
kind: ConfigMap
metadata:
  name: imocap-router
  namespace: imocap
  labels:
    app.kubernetes.io/part-of: imocap
data:
  router.json5: |
    {
      bus: {
        mode: "router",
        listen: ["tcp/0.0.0.0:7447", "tls/0.0.0.0:7448"],
        multicast_scouting: false,
        // mutual TLS on the tls/ endpoint (docs/security.md): the router's certificate, and the CA its peers' come from
        tls: {
          ca: "/etc/imocap/ca/ca.pem",          // Secret imocap-ca
          cert: "/etc/imocap/tls/router.pem",   // Secret imocap-cloud-router
          key: "/etc/imocap/tls/router.key",
        },
        zenoh: { "transport/link/tx/lease": 2000 },
      },
    }
