# hivt-server on Kubernetes: kubectl apply -k deploy/k8s (namespace: kubectl's current one).
# ingress.yaml is left out: it needs an ingress controller and a TLS secret (docs/deployment.md).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - configmap.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: hivt-serve
    newTag: 0.1.0
