hivt_add_test(hivt_service_test
  SOURCES proto_convert_test.cc grpc_status_test.cc predict_admission_test.cc
          predict_service_test.cc session_service_test.cc frames_test.cc
  DEPS hivt::service hivt::client_support prometheus-cpp::core
       absl::synchronization)
