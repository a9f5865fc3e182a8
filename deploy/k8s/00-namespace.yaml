# The namespace every imocap object lives in. Apply the whole folder: kubectl apply -f deploy/k8s/
apiVersion: v1
kind: Namespace
metadata:
  name: imocap
  labels:
    app.kubernetes.io/part-of: imocap
