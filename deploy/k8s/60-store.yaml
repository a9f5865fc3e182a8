# Store: every mocap/** message into MCAP files on its own PersistentVolumeClaim (one store per folder: a second
# replica would get a volume of its own and record everything twice; split by keys instead, deploy/README.md).
# Erasure and retention: kubectl -n imocap exec imocap-store-0 -- imocap store delete --subject SITE/PERSON
# (services/store/README.md).
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: imocap-store
  namespace: imocap
  labels: {app.kubernetes.io/name: store, app.kubernetes.io/part-of: imocap}
spec:
  serviceName: imocap-store
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: store, app.kubernetes.io/part-of: imocap}
  template:
    metadata:
      labels: {app.kubernetes.io/name: store, app.kubernetes.io/part-of: imocap}
    spec:
      terminationGracePeriodSeconds: 20   # SIGTERM: write what arrived, close every file with its index
      securityContext: {runAsNonRoot: true, runAsUser: 10001, runAsGroup: 20, fsGroup: 20}
      containers:
        - name: store
          image: imocap:latest
          imagePullPolicy: IfNotPresent
          args: ["store", "serve"]
          env:
            - {name: IMOCAP_CONFIG, value: /etc/imocap/config/imocap.json5}
            - name: IMOCAP_INSTANCE
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
          startupProbe:       # at start, truncated files are recovered first
            exec: {command: ["sh", "-c", "imocap health store --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 10
            timeoutSeconds: 8
            failureThreshold: 30
          readinessProbe:
            exec: {command: ["sh", "-c", "imocap health store --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 15
            timeoutSeconds: 8
          livenessProbe:
            exec: {command: ["sh", "-c", "imocap health store --instance \"$IMOCAP_INSTANCE\""]}
            periodSeconds: 30
            timeoutSeconds: 8
            failureThreshold: 4
          resources:
            requests: {cpu: 500m, memory: 512Mi}
            limits: {memory: 1Gi}       # max_pending_mb (256) is held in memory while the disk refuses
          securityContext: {allowPrivilegeEscalation: false, readOnlyRootFilesystem: true, capabilities: {drop: [ALL]}}
          volumeMounts:
            - {name: config, mountPath: /etc/imocap/config, readOnly: true}
            - {name: recordings, mountPath: /var/lib/imocap/recordings}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: config
          configMap: {name: imocap-config}
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: recordings
        labels: {app.kubernetes.io/name: store, app.kubernetes.io/part-of: imocap}
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 50Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: imocap-store
  namespace: imocap
  labels: {app.kubernetes.io/name: store, app.kubernetes.io/part-of: imocap}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: store, app.kubernetes.io/part-of: imocap}
