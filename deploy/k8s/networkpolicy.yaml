# Only pods labelled nfdt.io/client: "true" (farm jobs, the Indexed Job, tool
# pods) reach the servers; the kubelet's probes are not subject to it.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: nfdt-server
  labels:
    app.kubernetes.io/name: nfdt-server
    app.kubernetes.io/part-of: nfdt
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: nfdt-server
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector:
            matchLabels:
              nfdt.io/client: "true"
      ports:
        - port: 50051
          protocol: TCP
    # Prometheus (--metrics-listen, port "metrics"): pods labelled
    # nfdt.io/scraper: "true"; a scraper in another namespace needs a
    # namespaceSelector here too.
    - from:
        - podSelector:
            matchLabels:
              nfdt.io/scraper: "true"
      ports:
        - port: 9090
          protocol: TCP
